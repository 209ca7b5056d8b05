# @package _global_
# NN (128;64): python -m qdrl_torchrl.train +model=nn-128x64
defaults:
  - override /arch: nn
units: [128, 64]
