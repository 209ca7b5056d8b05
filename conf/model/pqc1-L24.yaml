# @package _global_
# PQC-1 with 24 layers: python -m qdrl_torchrl.train +model=pqc1-L24
defaults:
  - override /arch: pqc1
layers: 24
