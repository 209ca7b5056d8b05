# @package _global_
# NN (8;8): python -m qdrl_torchrl.train +model=nn-8x8
defaults:
  - override /arch: nn
units: [8, 8]
