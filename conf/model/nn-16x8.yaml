# @package _global_
# NN (16;8): python -m qdrl_torchrl.train +model=nn-16x8
defaults:
  - override /arch: nn
units: [16, 8]
