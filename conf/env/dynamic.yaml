# The 10x12 dynamic world with lidar and moving obstacles; never stops early (SPEC.md section 3 hyper-parameters).
# python -m qdrl_torchrl.train env=dynamic
name: "dynamic"
kind: turtlebot
gym_id: qdrl_torchrl/TurtlebotDynamic-v0
n_features: 12
n_actions: 3
n_qubits: 12
readout: single
max_episode_steps: 200
max_iterations: 100000
init_random_frames: 5000
eval_every: 100
eval_episodes: 10
solved_threshold: null
eps: {start: 1.0, min: 0.1, factor: 0.99, every: 500}
buffer_size: 20000
batch_size: 64
target_update_every: 100
gamma: 0.99
lr: {nn: 1.0e-3, input_scale: 1.0e-2, theta: 1.0e-3, output_scale: 1.0e-2}
progress_margin: 0.1
default_layers: {pqc1: 24, pqc3: 16}
default_units: [256, 128]
