# @package _global_
# PQC-1: one feature per qubit, RX(atan(lambda*s_q)) re-uploaded in every layer.
# python -m qdrl_torchrl.train arch=pqc1 layers=36
arch:
  name: pqc1
  backend: fast         # fast (our batched simulator) | pennylane (slow, exact reference)
layers: ${oc.select:paper_sizes.pqc1,12}        # the world's paper size, else 12
units: null
