# Appendix baseline: FrozenLake-v1 (4x4, not slippery), state as 4 binary digits times pi,
# reward -0.01 per step, -0.2 for a hole, +1 for the goal (paper Table hyper).
# python -m qdrl_torchrl.train env=frozenlake arch=nn
name: frozenlake
kind: frozenlake
gym_id: FrozenLake-v1
n_features: 4
n_actions: 4
n_qubits: 4
readout: single
max_episode_steps: 80
max_iterations: 2000
init_random_frames: 5000
eval_every: 25
eval_episodes: 10
# The optimal 6-step path scores exactly 0.95 (5 x -0.01 + 1): the paper's strict "> 0.95"
# can only be met through rounding, so we test "> 0.949", i.e. ">= 0.95".
solved_threshold: 0.949
eps: {start: 1.0, min: 0.1, factor: 0.9, every: 50}
buffer_size: 20000
batch_size: 64
target_update_every: 100
gamma: 0.99
lr: {nn: 1.0e-3, input_scale: 1.0e-2, theta: 1.0e-3, output_scale: 1.0e-2}
progress_margin: 0.1
default_layers: {pqc1: 15, pqc3: 5}
default_units: [128, 64]
