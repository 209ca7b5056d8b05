# @package _global_
# PQC-3 with 18 layers: python -m qdrl_torchrl.train +model=pqc3-L18
defaults:
  - override /arch: pqc3
layers: 18
