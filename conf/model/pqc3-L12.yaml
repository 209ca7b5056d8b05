# @package _global_
# PQC-3 with 12 layers: python -m qdrl_torchrl.train +model=pqc3-L12
defaults:
  - override /arch: pqc3
layers: 12
