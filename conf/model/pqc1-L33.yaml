# @package _global_
# PQC-1 with 33 layers: python -m qdrl_torchrl.train +model=pqc1-L33
defaults:
  - override /arch: pqc1
layers: 33
