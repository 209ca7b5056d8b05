# @package _global_
# PQC-1 with 15 layers: python -m qdrl_torchrl.train +model=pqc1-L15
defaults:
  - override /arch: pqc1
layers: 15
