arch:
  name: nn
layers: null
units:
- 256
- 128
env:
  name: 5x5
  kind: released
  max_episode_steps: 200
  solved_threshold: 10.0
eval:
  every: 100
  episodes: 10
seed: 0
max_iterations: 50000
init_random_frames: 5000
reference:
  code: released
  switches:
    init: keras
    loss_mean: batch
    boundary: masked
    prefetch: 'on'
    adam_epsilon: 1e-07
  switched: {}
  release_config:
    N_ITERATIONS: 50000
    COLLECT_STEPS: 1
    MAX_STEPS: 200
    INITIAL_COLLECT: 5000
    EVAL_RUNS: 10
    EVAL_EVERY: 100
    BATCH_SIZE: 64
    RB_CAPACITY: 20000
    EPSILON_START: 1.0
    EPSILON_MIN: 0.1
    EPSILON_DECAY: 0.99
    DECAY_EVERY: 250
    TARGET_UPDATE: 100
    GAMMA: 0.99
    ENV: DEFAULT_5x5_V0
    EVAL_THRESHOLD: 10.0
    TYPE: classic
    LRATE: 0.001
    LAYERS:
    - 256
    - 128
