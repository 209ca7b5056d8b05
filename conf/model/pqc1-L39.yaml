# @package _global_
# PQC-1 with 39 layers: python -m qdrl_torchrl.train +model=pqc1-L39
defaults:
  - override /arch: pqc1
layers: 39
