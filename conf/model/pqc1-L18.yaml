# @package _global_
# PQC-1 with 18 layers: python -m qdrl_torchrl.train +model=pqc1-L18
defaults:
  - override /arch: pqc1
layers: 18
