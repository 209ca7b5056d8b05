# @package _global_
# A tiny end-to-end sweep (2 archs x 2 seeds on 3x3, 300 iterations): checks the machinery.
# python -m qdrl_torchrl.train -m +sweep=smoke
defaults:
  - override /env: 3x3
  - override /hydra/launcher: local
out_dir: runs/smoke
max_iterations: 300
init_random_frames: 200
hydra:
  sweeper:
    params:
      +model: nn-16x16,pqc1-L12
      seed: range(0,2)
