# @package _global_
# PQC-3 with 8 layers: python -m qdrl_torchrl.train +model=pqc3-L8
defaults:
  - override /arch: pqc3
layers: 8
