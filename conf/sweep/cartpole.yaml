# @package _global_
# Paper appendix: CartPole-v1, NN (256;128) and PQC-1 L=5 on 4 qubits (<Z0Z1>, <Z2Z3>), 20 seeds.
# python -m qdrl_torchrl.train -m +sweep=cartpole
defaults:
  - override /env: cartpole
  - override /hydra/launcher: local
out_dir: runs/cartpole
hydra:
  sweeper:
    params:
      arch: nn,pqc1
      seed: range(0,20)
