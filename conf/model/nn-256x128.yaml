# @package _global_
# NN (256;128): python -m qdrl_torchrl.train +model=nn-256x128
defaults:
  - override /arch: nn
units: [256, 128]
