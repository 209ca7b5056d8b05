# Main config of `python -m qdrl_torchrl.train`.
# Example: python -m qdrl_torchrl.train arch=pqc1 layers=36 env=5x5 seed=3
defaults:
  - arch: pqc1          # nn | pqc1 | pqc3   (sets layers or units from the env's defaults)
  - env: 3x3            # 3x3 | 4x4 | 5x5 | dynamic | frozenlake | cartpole
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

seed: null              # null: drawn from the OS at start, always logged in meta.json
torch_threads: 1        # one thread per run: small nets are 20-60x slower with one per core
device: cpu             # the learner's device; "cuda" works when a GPU is present

# Budget: defaults to the env's paper values; override for quick runs.
max_iterations: ${env.max_iterations}
init_random_frames: ${env.init_random_frames}

loss: huber             # huber (released code) | l2 (paper's text)
log_every: 100          # iterations between train/* and time/* scalars
checkpoint_every: 1000  # iterations between checkpoints (also one at the end)
progress: auto          # auto: a tqdm bar on a terminal only | true | false

out_dir: runs           # all runs go under this root
run_dir: null           # null: ${out_dir}/<env>-<arch>-<size>-seed<seed>

hydra:
  output_subdir: null   # the run directory holds the resolved config itself
  run:
    dir: .
  sweep:
    dir: ${out_dir}
    subdir: .hydra-jobs/${hydra.job.num}
  job:
    chdir: false
