# @package _global_
# PQC-3 with 26 layers: python -m qdrl_torchrl.train +model=pqc3-L26
defaults:
  - override /arch: pqc3
layers: 26
