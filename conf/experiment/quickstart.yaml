# @package _global_
# The README's first command (`make run`): NN (256;128) on the 3x3 world with the paper's
# settings but at most 10,000 iterations (the paper's mean to solve is 7,495): a few minutes on one core.
# python -m qdrl_torchrl.train +experiment=quickstart
defaults:
  - override /env: 3x3
  - override /arch: nn
units: [256, 128]
max_iterations: 10000
out_dir: runs/quickstart
