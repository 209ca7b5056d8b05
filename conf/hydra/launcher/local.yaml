# Local parallel runs with Hydra's joblib launcher: one process per run, one torch thread each.
# python -m qdrl_torchrl.train -m +sweep=smoke hydra/launcher=local hydra.launcher.n_jobs=2
defaults:
  - joblib
n_jobs: 2          # runs at a time; use the number of cores
backend: loky
prefer: processes
