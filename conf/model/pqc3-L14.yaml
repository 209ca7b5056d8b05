# @package _global_
# PQC-3 with 14 layers: python -m qdrl_torchrl.train +model=pqc3-L14
defaults:
  - override /arch: pqc3
layers: 14
