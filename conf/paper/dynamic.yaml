# @package _global_
# What the paper (Table hyper, Table dyn_stats) sets for the dynamic world beyond the defaults.
max_iterations: 100000
algo:
  eps: {every: 500}
paper_sizes: {pqc1: 24, pqc3: 16}
