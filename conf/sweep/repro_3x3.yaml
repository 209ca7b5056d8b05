# @package _global_
# The reduced reproduction of docs/REPRODUCTION.md: the 3x3 world, the paper's smallest NN of
# Table scaling, its largest NN, and the best PQC-1 and PQC-3 (~444 parameters each).
# python -m qdrl_torchrl.train -m +sweep=repro_3x3 'seed=range(0,10)'
defaults:
  - override /env: 3x3
  - override /hydra/launcher: local
out_dir: runs/repro_3x3
hydra:
  sweeper:
    params:
      +model: nn-16x16,nn-256x128,pqc1-L36,pqc3-L24
      seed: range(0,5)
