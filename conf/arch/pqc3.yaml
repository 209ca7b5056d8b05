# @package _global_
# PQC-3, short for arch=pqc circuit=pqc3 (the same network, every override alike; runs are named
# pqc3): every qubit encodes three features with RX-RY-RX (the whole state on 3 qubits).
# One difference: where the world has no paper size (env=gym), the default is 8 layers, not 12.
# python -m qdrl_torchrl.train arch=pqc3 layers=24
defaults:
  - /circuit: pqc3
arch:
  name: pqc3
layers: ${oc.select:paper_sizes.pqc3,8}         # the world's paper size, else 8
