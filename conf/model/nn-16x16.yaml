# @package _global_
# NN (16;16): python -m qdrl_torchrl.train +model=nn-16x16
defaults:
  - override /arch: nn
units: [16, 16]
