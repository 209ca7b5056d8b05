# @package _global_
# Beyond the paper, stage B of docs/REPRODUCTION.md ("Finite shots and gate noise: plan"): 3x3,
# the paper's PQC-3 L=24 with every readout an N-shot estimate (N = 10,000 and 1,000) and
# parameter-shift gradients from N-shot circuits, seeds 0-4 as single runs (lockstep is refused
# with shots), at most 20,000 iterations. 0.15-0.31 s per iteration (measured): 6-64 minutes a run.
# python -m qdrl_torchrl.train -m +sweep=shots_3x3 hydra.launcher.n_jobs=2
# (+model=pqc1-L36 for the other circuit; arch.shots=100 for stage C)
# python -m qdrl_torchrl.analysis report runs/shots_3x3 docs/results/repro_3x3 \
#     docs/results/scaling_3x3 docs/results/released_wiring --out reports/shots_3x3   (beside the exact runs)
defaults:
  - override /env: 3x3
  - override /hydra/launcher: local
out_dir: runs/shots_3x3
max_iterations: 20000
arch:
  gradient: parameter_shift
hydra:
  sweeper:
    params:
      +model: pqc3-L24
      arch.shots: 10000,1000
      seed: range(0,5)
