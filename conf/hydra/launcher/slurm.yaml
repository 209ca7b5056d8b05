# SLURM clusters through Hydra's submitit launcher: one array task per run.
# python -m qdrl_torchrl.train -m +sweep=static_3x3 hydra/launcher=slurm \
#     hydra.launcher.partition=cpu hydra.launcher.timeout_min=120
# Expected run times (docs/BENCHMARKS.md): a static run needs at most 50,000 iterations; at
# ~10-25 s per 1,000 iterations on one core that is <= 15-25 min; dynamic runs (100,000
# iterations) of the 12-qubit PQCs take several hours: raise timeout_min (runs resume).
defaults:
  - submitit_slurm
partition: null          # your cluster's CPU partition
timeout_min: 60
cpus_per_task: 1         # one torch thread per run
tasks_per_node: 1
mem_gb: 4
nodes: 1
array_parallelism: 128   # runs at a time
setup:
  - export OMP_NUM_THREADS=1
