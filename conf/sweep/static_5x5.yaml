# @package _global_
# Paper Table res5: the 5x5 world, 3 architectures x 10 sizes x 20 seeds = 600 runs.
# python -m qdrl_torchrl.train -m +sweep=static_5x5                      (local, joblib)
# python -m qdrl_torchrl.train -m +sweep=static_5x5 hydra/launcher=slurm (SLURM, submitit)
# Rerunning skips complete runs and resumes interrupted ones.
defaults:
  - /grid@hydra.sweeper.params: paper
  - override /env: 5x5
  - override /hydra/launcher: local
out_dir: runs/static_5x5
hydra:
  sweeper:
    params:
      seed: range(0,20)
