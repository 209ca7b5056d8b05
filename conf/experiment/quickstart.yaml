# @package _global_
# The README's first command (`make run`): a short NN run on the 3x3 world, a few minutes on one core.
# python -m qdrl_torchrl.train +experiment=quickstart
defaults:
  - override /env: 3x3
  - override /arch: nn
units: [64, 32]
max_iterations: 3000
init_random_frames: 1000
out_dir: runs/quickstart
progress: true
