# @package _global_
# NN (32;32): python -m qdrl_torchrl.train +model=nn-32x32
defaults:
  - override /arch: nn
units: [32, 32]
