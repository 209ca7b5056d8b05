# @package _global_
# PQC-3 with 24 layers: python -m qdrl_torchrl.train +model=pqc3-L24
defaults:
  - override /arch: pqc3
layers: 24
