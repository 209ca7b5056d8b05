# SLURM clusters through Hydra's submitit launcher: one job array per sweep, one task per run.
# python -m qdrl_torchrl.train -m +sweep=static_3x3 hydra/launcher=slurm \
#     hydra.launcher.partition=cpu hydra.launcher.timeout_min=120
# Try a sweep on a local SLURM first: scripts/local-slurm.sh up (docs/TRAINING.md, "SLURM").
# Needs SLURM's accounting (sacct): submitit reads the jobs' states from it.
#
# Time limits: submitit asks SLURM for SIGUSR2 signal_delay_s before a job's limit; the run
# checkpoints after the iteration in progress, and submitit requeues the job (the launcher's
# checkpoint()), which resumes bit-identically. A run may go through max_num_timeout limits, so
# a run longer than timeout_min (a 12-qubit dynamic run: about a day of a core) needs no more
# than timeout_min x (max_num_timeout + 1) in all. Static runs take at most 15-25 min on one core
# (docs/BENCHMARKS.md); rerunning the sweep command finishes whatever did not complete.
defaults:
  - submitit_slurm
# qdrl_torchrl/slurm.py: hydra-submitit-launcher's launcher, waiting for every job and failing
# the sweep with one line per run that did not complete (the run and its log)
_target_: hydra_plugins.qdrl_torchrl.SlurmLauncher
partition: null          # your cluster's CPU partition
timeout_min: 60
# A stop costs at most one iteration and one evaluation (a 12-qubit PQC's: about 10 s on one
# core) plus the checkpoint (under 0.1 s, 2.6 MB with a full 20,000-transition buffer); SLURM
# signals up to 30-60 s early (it checks limits every 30 s), never late.
signal_delay_s: 60
max_num_timeout: 50      # time limits per run before its job fails (then: rerun the sweep)
cpus_per_task: 1         # one torch thread per run; 12-qubit PQCs: more, with torch_threads=auto
tasks_per_node: 1
mem_gb: 4
nodes: 1
array_parallelism: 128   # runs at a time
setup:
  - export OMP_NUM_THREADS=1
