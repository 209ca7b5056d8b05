# @package _global_
# Paper appendix: FrozenLake-v1, NN (128;64) and PQC-1 L=15 on 4 qubits, 20 seeds each.
# python -m qdrl_torchrl.train -m +sweep=frozenlake
defaults:
  - override /env: frozenlake
  - override /hydra/launcher: local
out_dir: runs/frozenlake
hydra:
  sweeper:
    params:
      +model: nn-128x64,pqc1-L15
      seed: range(0,20)
