# @package _global_
# PQC-1 with 27 layers: python -m qdrl_torchrl.train +model=pqc1-L27
defaults:
  - override /arch: pqc1
layers: 27
