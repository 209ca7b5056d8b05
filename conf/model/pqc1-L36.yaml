# @package _global_
# PQC-1 with 36 layers: python -m qdrl_torchrl.train +model=pqc1-L36
defaults:
  - override /arch: pqc1
layers: 36
