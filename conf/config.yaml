# Main config of `python -m qdrl_torchrl.train`; its typed schema is qdrl_torchrl/config.py.
# Example: python -m qdrl_torchrl.train arch=pqc1 layers=36 env=5x5 seed=3
# Groups by pipeline part: env/ (the world), arch/ (the Q-function), algo/ (double DQN), and
# paper/<env> (only what the paper changes for that world; picked by the env's name).
defaults:
  - schema              # the typed schema (registered by qdrl_torchrl/config.py)
  - _self_
  - arch: pqc1          # nn | pqc1 | pqc3   (sized by layers=L or units=[u1,u2])
  - env: 3x3            # 3x3 | 4x4 | 5x5 | dynamic | frozenlake | cartpole | gym (your own)
  - algo: dqn           # double DQN with the paper's static-world settings
  - optional paper: ${env}
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

seed: null              # null: drawn from the OS at start, always logged in meta.json
torch_threads: 1        # 1 | N | auto (12-qubit circuits on a machine of their own: training/threads.py)
device: cpu             # the learner's device; "cuda" works when a GPU is present

# Budget (the paper's static-world values; paper/<env>.yaml changes them per world).
max_iterations: 50000
init_random_frames: 5000
eval:
  every: 100            # iterations between greedy evaluations (and one at iteration 0)
  episodes: 10          # episodes per evaluation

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
  help:
    # train --help ends with every key of the typed schema and its comment (qdrl_torchrl/schema_help.py)
    footer: |-
      ${qdrl_schema_keys:}

      Powered by Hydra (https://hydra.cc)
      Use --hydra-help to view Hydra specific help
