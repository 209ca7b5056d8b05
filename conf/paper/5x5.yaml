# @package _global_
# What the paper (Table hyper, Table res5) sets for the 5x5 world beyond the defaults.
paper_sizes: {pqc1: 39, pqc3: 26}
