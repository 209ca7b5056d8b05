# @package _global_
# The released code's agent and world, option by option (qdrl_torchrl/fidelity.py; docs/TRAINING.md,
# "Fidelity to the released code"): Keras's NN init, the released robot (collision body, wheel radii,
# pybullet's default solver settings), spherical cylinder collisions, resets that carry the robot's
# motion over, the released evaluation (10 episodes in turn on one persistent env) and the released
# replay buffer's masked pair at every episode boundary, counted in the loss's mean.
# python -m qdrl_torchrl.train +fidelity=released env=5x5 arch=nn units=[256,128] seed=0 lockstep=10
arch:
  init: keras
env:
  robot: released
  cylinders: sphere
  reset: released
eval:
  mode: released
algo:
  boundary: released
