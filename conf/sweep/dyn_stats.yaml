# @package _global_
# Paper Table dyn_stats: the dynamic world, NN (256;128), PQC-1 L=24 and PQC-3 L=16 on
# 12 qubits, 10 seeds each (100,000 iterations per run, no early stop).
# python -m qdrl_torchrl.train -m +sweep=dyn_stats hydra/launcher=slurm
defaults:
  - override /env: dynamic
  - override /hydra/launcher: local
out_dir: runs/dyn_stats
hydra:
  sweeper:
    params:
      +model: nn-256x128,pqc1-L24,pqc3-L16
      seed: range(0,10)
