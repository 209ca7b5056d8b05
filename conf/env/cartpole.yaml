# Appendix baseline: CartPole-v1 (500 steps).
# python -m qdrl_torchrl.train env=cartpole arch=pqc1
name: cartpole
kind: cartpole
gym_id: CartPole-v1
max_episode_steps: 500
solved_threshold: 475.0
