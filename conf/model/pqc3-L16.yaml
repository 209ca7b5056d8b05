# @package _global_
# PQC-3 with 16 layers: python -m qdrl_torchrl.train +model=pqc3-L16
defaults:
  - override /arch: pqc3
layers: 16
