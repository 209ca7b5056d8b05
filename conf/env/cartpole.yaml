# Appendix baseline: CartPole-v1 (500 steps); PQC-1 on 4 qubits reads <Z0 Z1> w0 and <Z2 Z3> w1.
# python -m qdrl_torchrl.train env=cartpole arch=pqc1
name: cartpole
kind: cartpole
gym_id: CartPole-v1
n_features: 4
n_actions: 2
n_qubits: 4
readout: pairs
max_episode_steps: 500
max_iterations: 10000
init_random_frames: 5000
eval_every: 100
eval_episodes: 100
solved_threshold: 475.0
eps: {start: 1.0, min: 0.05, factor: 0.95, every: 100}
buffer_size: 20000
batch_size: 64
target_update_every: 10
gamma: 0.99
lr: {nn: 1.0e-2, input_scale: 1.0e-3, theta: 5.0e-3, output_scale: 1.0e-1}
progress_margin: 0.1
default_layers: {pqc1: 5, pqc3: 5}
default_units: [256, 128]
