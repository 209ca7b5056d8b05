# @package _global_
# What the paper's appendix sets for FrozenLake beyond the defaults.
max_iterations: 2000
eval: {every: 25}
algo:
  eps: {factor: 0.9, every: 50}
paper_sizes: {nn: [128, 64], pqc1: 15, pqc3: 5}
