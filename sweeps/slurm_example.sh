#!/usr/bin/env bash
# Submit the paper's three static tables and the dynamic runs to a SLURM cluster.
# Each run is one array task with one CPU; rerun this script to finish runs that hit the
# time limit (complete runs are skipped, interrupted ones resume from their checkpoints).
set -euo pipefail
cd "$(dirname "$0")/.."
PARTITION=${PARTITION:-cpu}

for world in 3x3 4x4 5x5; do
  .venv/bin/python -m qdrl_torchrl.train -m +sweep=static_${world} hydra/launcher=slurm \
    hydra.launcher.partition="$PARTITION" hydra.launcher.timeout_min=60 \
    hydra.launcher.mem_gb=4 hydra.launcher.array_parallelism=300
done

# 12-qubit dynamic runs: 100,000 iterations each, several hours; checkpoints every 1,000
.venv/bin/python -m qdrl_torchrl.train -m +sweep=dyn_stats hydra/launcher=slurm \
  hydra.launcher.partition="$PARTITION" hydra.launcher.timeout_min=720 hydra.launcher.mem_gb=8
