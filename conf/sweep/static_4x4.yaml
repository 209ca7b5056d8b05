# @package _global_
# Paper Table res4: the 4x4 world, 3 architectures x 10 sizes x 20 seeds = 600 runs.
# python -m qdrl_torchrl.train -m +sweep=static_4x4                      (local, joblib)
# python -m qdrl_torchrl.train -m +sweep=static_4x4 hydra/launcher=slurm (SLURM, submitit)
# Rerunning skips complete runs and resumes interrupted ones.
defaults:
  - /grid@hydra.sweeper.params: paper
  - override /env: 4x4
  - override /hydra/launcher: local
out_dir: runs/static_4x4
hydra:
  sweeper:
    params:
      seed: range(0,20)
