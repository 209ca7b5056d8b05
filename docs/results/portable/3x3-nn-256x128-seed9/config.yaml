arch:
  name: nn
  backend: fast
  readout: single
  shots: null
  gradient: exact
  noise: null
  init: torch
circuit: null
layers: null
units:
- 256
- 128
env:
  name: 3x3
  kind: turtlebot
  gym_id: qdrl_torchrl/Turtlebot3x3-v0
  max_episode_steps: 200
  solved_threshold: 10.5
  progress_margin: 0.1
  robot: lean
  cylinders: cylinder
  reset: exact
  physics: auto
algo:
  eps:
    start: 1.0
    min: 0.1
    factor: 0.99
    every: 250
  buffer_size: 20000
  batch_size: 64
  target_update_every: 100
  gamma: 0.99
  lr:
    nn: 0.001
    input_scale: 0.01
    theta: 0.001
    output_scale: 0.01
  loss: huber
  boundary: none
eval:
  every: 100
  episodes: 10
  mode: auto
paper_sizes:
  pqc1: 36
  pqc3: 24
seed: 9
torch_threads: 1
device: cpu
max_iterations: 50000
init_random_frames: 5000
log_every: 100
checkpoint_every: 1000
progress: false
out_dir: /work/runs/portable/here
run_dir: null
lockstep: 1
kernels: portable
logger:
  extra: []
buffer:
  kind: uniform
  alpha: 0.6
  beta: 0.4
