# @package _global_
# What the paper (Table hyper, Table res4) sets for the 4x4 world beyond the defaults.
paper_sizes: {pqc1: 39, pqc3: 26}
