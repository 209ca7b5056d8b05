# The released code's configuration for every world, architecture and size of the paper, as data.
# The release ships two Turtlebot configs (3x3 NN (32;16), 5x5 PQC-3 L=12); the others follow the
# paper's protocol (Sec. IV, Table hyper) and thresholds (Tables res3-res5), in the release's own
# keys, which run_released.py hands to its modules unchanged.
protocol:              # every static world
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
worlds:                # world -> the release's env key and solve threshold
  3x3: {ENV: DEFAULT_3x3_V0, EVAL_THRESHOLD: 10.5}
  4x4: {ENV: DEFAULT_4x4_V0, EVAL_THRESHOLD: 11.0}
  5x5: {ENV: DEFAULT_5x5_V0, EVAL_THRESHOLD: 10.0}
archs:
  nn:                  # size: units "u1x u2", e.g. 256x128
    TYPE: classic
    LRATE: 0.001
  pqc1:                # size: layers L; encoding "input_style 1" (one RX per qubit and layer)
    TYPE: quantum
    INPUT_LRATE: 0.01
    CIRCUIT_LRATE: 0.001
    OUTPUT_LRATE: 0.01
    QUANTUM_MODEL_CONFIG: {n_qubits: 3, input_style: 1, rot_per_unitary: 3, data_reupload: true,
                           trainable_input: true, zero_layer: true, rescale: false, n_states: 3,
                           n_actions: 3}
  pqc3:                # size: layers L; encoding "input_style 3" (RX RY RX of all three features)
    TYPE: quantum
    INPUT_LRATE: 0.01
    CIRCUIT_LRATE: 0.001
    OUTPUT_LRATE: 0.01
    QUANTUM_MODEL_CONFIG: {n_qubits: 3, input_style: 3, rot_per_unitary: 3, data_reupload: true,
                           trainable_input: true, zero_layer: true, rescale: false, n_states: 3,
                           n_actions: 3}
# The paper's sizes (Tables conf_nn, conf_pqc): what --size accepts for each arch.
sizes:
  nn: [8x8, 16x8, 16x16, 32x16, 32x32, 64x32, 64x64, 128x64, 128x128, 256x128]
  pqc1: [L12, L15, L18, L21, L24, L27, L30, L33, L36, L39]
  pqc3: [L8, L10, L12, L14, L16, L18, L20, L22, L24, L26]
