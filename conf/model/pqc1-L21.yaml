# @package _global_
# PQC-1 with 21 layers: python -m qdrl_torchrl.train +model=pqc1-L21
defaults:
  - override /arch: pqc1
layers: 21
