# @package _global_
# PQC-1 with 12 layers: python -m qdrl_torchrl.train +model=pqc1-L12
defaults:
  - override /arch: pqc1
layers: 12
