# @package _global_
# Classical baseline: Linear(|s|,u1)-ReLU-Linear(u1,u2)-ReLU-Linear(u2,|A|).
# python -m qdrl_torchrl.train arch=nn units=[64,32]
arch:
  name: nn
units: ${oc.select:paper_sizes.nn,[256,128]}   # the world's paper size, else (256;128)
