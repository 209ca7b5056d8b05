# Double DQN (paper Sec. 3, Table hyper: the static worlds' values; paper/<env>.yaml changes them).
# python -m qdrl_torchrl.train algo.loss=l2 algo.eps.every=500
eps: {start: 1.0, min: 0.1, factor: 0.99, every: 250}   # eps = max(min, start * factor^(t // every))
buffer_size: 20000
batch_size: 64
target_update_every: 100  # hard copy of the online weights every N optimizer steps
gamma: 0.99
lr: {nn: 1.0e-3, input_scale: 1.0e-2, theta: 1.0e-3, output_scale: 1.0e-2}  # Adam, per group
loss: huber               # huber (released code) | l2 (paper's text)
