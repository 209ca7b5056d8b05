# @package _global_
# Beyond the paper, stage A of docs/REPRODUCTION.md ("Finite shots and gate noise: plan"): 3x3,
# the paper's PQC-3 L=24 and PQC-1 L=36 with depolarizing noise p = 1e-4 and 1e-3 after every
# gate (exact values), seeds 0-4 as one lockstep group per cell (4 jobs), at most 20,000 iterations.
# python -m qdrl_torchrl.train -m +sweep=noise_3x3 hydra.launcher.n_jobs=2
# python -m qdrl_torchrl.analysis report runs/noise_3x3 docs/results/repro_3x3 \
#     docs/results/released_wiring/3x3-pqc1-L36-seed* --out reports/noise_3x3   (beside the exact runs)
defaults:
  - override /env: 3x3
  - override /hydra/launcher: local
out_dir: runs/noise_3x3
lockstep: 5
max_iterations: 20000
hydra:
  sweeper:
    params:
      +model: pqc3-L24,pqc1-L36
      arch.noise: 1e-4,1e-3
      seed: 0
