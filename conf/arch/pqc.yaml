# @package _global_
# Any data re-uploading circuit: the ansatz is conf/circuit/<name>.yaml (circuit=<name>, default
# pqc1), its size layers=L (default: the world's paper size of that circuit, else 12).
# arch.backend: fast (our batched simulator, the default) | pennylane (slow, exact reference).
# python -m qdrl_torchrl.train arch=pqc circuit=hea layers=20 env=3x3
defaults:
  - /circuit: pqc1
arch:
  name: pqc
layers: ${oc.select:paper_sizes.${circuit.name},12}
