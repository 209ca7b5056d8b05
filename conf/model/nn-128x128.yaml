# @package _global_
# NN (128;128): python -m qdrl_torchrl.train +model=nn-128x128
defaults:
  - override /arch: nn
units: [128, 128]
