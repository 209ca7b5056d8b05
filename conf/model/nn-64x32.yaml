# @package _global_
# NN (64;32): python -m qdrl_torchrl.train +model=nn-64x32
defaults:
  - override /arch: nn
units: [64, 32]
