# @package _global_
# Classical baseline: Linear(|s|,u1)-ReLU-Linear(u1,u2)-ReLU-Linear(u2,|A|).
# python -m qdrl_torchrl.train arch=nn units=[64,32]
arch:
  name: nn
  backend: fast         # unused by the NN; kept so every arch has the same keys
layers: null
units: ${env.default_units}
