# @package _global_
# Paper Table res3: the 3x3 world, 3 architectures x 10 sizes x 20 seeds = 600 runs.
# python -m qdrl_torchrl.train -m +sweep=static_3x3                      (local, joblib)
# python -m qdrl_torchrl.train -m +sweep=static_3x3 hydra/launcher=slurm (SLURM, submitit)
# Rerunning skips complete runs and resumes interrupted ones.
defaults:
  - override /env: 3x3
  - override /hydra/launcher: local
out_dir: runs/static_3x3
hydra:
  sweeper:
    params:
      +model: nn-8x8,nn-16x8,nn-16x16,nn-32x16,nn-32x32,nn-64x32,nn-64x64,nn-128x64,nn-128x128,nn-256x128,pqc1-L12,pqc1-L15,pqc1-L18,pqc1-L21,pqc1-L24,pqc1-L27,pqc1-L30,pqc1-L33,pqc1-L36,pqc1-L39,pqc3-L8,pqc3-L10,pqc3-L12,pqc3-L14,pqc3-L16,pqc3-L18,pqc3-L20,pqc3-L22,pqc3-L24,pqc3-L26
      seed: range(0,20)
