# @package _global_
# NN (32;16): python -m qdrl_torchrl.train +model=nn-32x16
defaults:
  - override /arch: nn
units: [32, 16]
