# @package _global_
# PQC-1 with 30 layers: python -m qdrl_torchrl.train +model=pqc1-L30
defaults:
  - override /arch: pqc1
layers: 30
