# @package _global_
# What the paper (Table hyper, Table res3) sets for the 3x3 world beyond the defaults.
paper_sizes: {pqc1: 36, pqc3: 24}
