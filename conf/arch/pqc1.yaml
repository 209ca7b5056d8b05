# @package _global_
# PQC-1, short for arch=pqc circuit=pqc1 (the same network, every override alike; runs are named
# pqc1): one feature per qubit, RX(atan(lambda*s_q)) re-uploaded in every layer.
# python -m qdrl_torchrl.train arch=pqc1 layers=36
defaults:
  - /circuit: pqc1
arch:
  name: pqc1
layers: ${oc.select:paper_sizes.pqc1,12}        # the world's paper size, else 12
