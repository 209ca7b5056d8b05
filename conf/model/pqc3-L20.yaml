# @package _global_
# PQC-3 with 20 layers: python -m qdrl_torchrl.train +model=pqc3-L20
defaults:
  - override /arch: pqc3
layers: 20
