# @package _global_
# Paper Table scaling, the 4x4 world: its 8 configurations x seeds 0-19, as lockstep groups of 10
# seeds (seed=0,10 lockstep=10: two jobs per configuration, each training 10 seeds in one process).
# python -m qdrl_torchrl.train -m +sweep=scaling_4x4                         (local, joblib)
# python -m qdrl_torchrl.train -m +sweep=scaling_4x4 hydra/launcher=slurm    (SLURM: one job per group)
# Rerunning skips complete runs and resumes interrupted groups.
defaults:
  - override /env: 4x4
  - override /hydra/launcher: local
out_dir: runs/scaling_4x4
lockstep: 10
hydra:
  sweeper:
    params:
      +model: nn-16x8,nn-16x16,nn-64x32,nn-256x128,pqc1-L36,pqc1-L39,pqc3-L24,pqc3-L26
      seed: 0,10
