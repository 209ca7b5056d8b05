# @package _global_
# PQC-3 with 10 layers: python -m qdrl_torchrl.train +model=pqc3-L10
defaults:
  - override /arch: pqc3
layers: 10
