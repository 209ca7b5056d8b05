# @package _global_
# NN (64;64): python -m qdrl_torchrl.train +model=nn-64x64
defaults:
  - override /arch: nn
units: [64, 64]
