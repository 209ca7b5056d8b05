# @package _global_
# The paper's PQC-1 feature wiring against the one its released code ran (docs/MODELS.md):
# 3x3, PQC-1 L=36, the same 10 seeds with circuit=pqc1 and circuit=pqc1_released (20 runs).
# python -m qdrl_torchrl.train -m +sweep=released_wiring
# Rerunning skips complete runs and resumes interrupted ones.
defaults:
  - override /env: 3x3
  - override /arch: pqc
  - override /hydra/launcher: local
layers: 36
out_dir: runs/released_wiring
hydra:
  sweeper:
    params:
      circuit: pqc1,pqc1_released
      seed: range(0,10)
