# @package _global_
# What the paper's appendix sets for CartPole beyond the defaults; PQC-1 on 4 qubits reads
# <Z0 Z1> w0 and <Z2 Z3> w1.
max_iterations: 10000
eval: {episodes: 100}
algo:
  eps: {min: 0.05, factor: 0.95, every: 100}
  target_update_every: 10
  lr: {nn: 1.0e-2, input_scale: 1.0e-3, theta: 5.0e-3, output_scale: 1.0e-1}
arch: {readout: pairs}
paper_sizes: {pqc1: 5, pqc3: 5}
