# Your own env: any registered gymnasium id with a Discrete action space and a float32 Box
# observation (shapes are read from its spaces; nothing of this package is passed to it).
# python -m qdrl_torchrl.train env=gym env.gym_id=my_pkg:MyEnv-v0 arch=nn env.solved_threshold=0.9
name: gym
kind: gym
gym_id: ???             # required: an id gymnasium.make accepts ("module:Id-v0" imports module)
# env.max_episode_steps: the episode cap (default 200)
solved_threshold: null  # null: no solve criterion, the full budget runs
