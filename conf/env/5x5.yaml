# The 5x5 world (SPEC.md section 3 hyper-parameters).
# python -m qdrl_torchrl.train env=5x5
name: "5x5"
kind: turtlebot
gym_id: qdrl_torchrl/Turtlebot5x5-v0
n_features: 3
n_actions: 3
n_qubits: 3
readout: single
max_episode_steps: 200
max_iterations: 50000
init_random_frames: 5000
eval_every: 100
eval_episodes: 10
solved_threshold: 10.0
eps: {start: 1.0, min: 0.1, factor: 0.99, every: 250}
buffer_size: 20000
batch_size: 64
target_update_every: 100
gamma: 0.99
lr: {nn: 1.0e-3, input_scale: 1.0e-2, theta: 1.0e-3, output_scale: 1.0e-2}
progress_margin: 0.1
default_layers: {pqc1: 39, pqc3: 26}
default_units: [256, 128]
