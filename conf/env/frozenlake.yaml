# Appendix baseline: FrozenLake-v1 (4x4, not slippery), state as 4 binary digits times pi,
# reward -0.01 per step, -0.2 for a hole, +1 for the goal (paper Table hyper).
# python -m qdrl_torchrl.train env=frozenlake arch=nn
name: frozenlake
kind: frozenlake
gym_id: FrozenLake-v1
max_episode_steps: 80
# The optimal 6-step path scores exactly 0.95 (5 x -0.01 + 1): the paper's strict "> 0.95"
# can only be met through rounding, so we test "> 0.949", i.e. ">= 0.95".
solved_threshold: 0.949
