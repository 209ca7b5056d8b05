# @package _global_
# The 5x5 part of docs/REPRODUCTION.md: the paper's best configuration per architecture in 5x5
# (Table scaling: NN (256;128), PQC-1 L=39, PQC-3 L=26).
# python -m qdrl_torchrl.train -m +sweep=repro_5x5 'seed=range(0,3)'
defaults:
  - override /env: 5x5
  - override /hydra/launcher: local
out_dir: runs/repro_5x5
hydra:
  sweeper:
    params:
      +model: nn-256x128,pqc1-L39,pqc3-L26
      seed: range(0,3)
