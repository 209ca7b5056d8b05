# @package _global_
# PQC-3: every qubit encodes three features with RX-RY-RX (the whole state on 3 qubits).
# python -m qdrl_torchrl.train arch=pqc3 layers=24
arch:
  name: pqc3
  backend: fast
layers: ${oc.select:paper_sizes.pqc3,8}         # the world's paper size, else 8
units: null
