# @package _global_
# PQC-3 with 22 layers: python -m qdrl_torchrl.train +model=pqc3-L22
defaults:
  - override /arch: pqc3
layers: 22
