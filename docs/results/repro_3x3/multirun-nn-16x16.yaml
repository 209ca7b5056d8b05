hydra:
  run:
    dir: .
  sweep:
    dir: ${out_dir}
    subdir: .hydra-jobs/${hydra.job.num}
  launcher:
    _target_: hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher
    n_jobs: 2
    backend: loky
    prefer: processes
    require: null
    verbose: 0
    timeout: null
    pre_dispatch: 2*n_jobs
    batch_size: auto
    temp_folder: null
    max_nbytes: null
    mmap_mode: r
  sweeper:
    _target_: hydra._internal.core_plugins.basic_sweeper.BasicSweeper
    max_batch_size: null
    params:
      +model: nn-16x16,nn-256x128,pqc1-L36,pqc3-L24
      seed: range(0,5)
  help:
    app_name: ${hydra.job.name}
    header: '${hydra.help.app_name} is powered by Hydra.

      '
    footer: 'Powered by Hydra (https://hydra.cc)

      Use --hydra-help to view Hydra specific help

      '
    template: '${hydra.help.header}

      == Configuration groups ==

      Compose your configuration from those groups (group=option)


      $APP_CONFIG_GROUPS


      == Config ==

      Override anything in the config (foo.bar=value)


      $CONFIG


      ${hydra.help.footer}

      '
  hydra_help:
    template: 'Hydra (${hydra.runtime.version})

      See https://hydra.cc for more info.


      == Flags ==

      $FLAGS_HELP


      == Configuration groups ==

      Compose your configuration from those groups (For example, append hydra/job_logging=disabled
      to command line)


      $HYDRA_CONFIG_GROUPS


      Use ''--cfg hydra'' to Show the Hydra config.

      '
    hydra_help: ???
  hydra_logging:
    version: 1
    root: null
    disable_existing_loggers: false
  job_logging:
    version: 1
    root: null
    disable_existing_loggers: false
  env: {}
  mode: MULTIRUN
  searchpath: []
  callbacks: {}
  output_subdir: null
  overrides:
    hydra:
    - hydra.launcher.n_jobs=2
    - hydra.mode=MULTIRUN
    task:
    - +sweep=repro_3x3
    - +model=nn-16x16
    - seed=range(0,10)
  job:
    name: train
    chdir: false
    override_dirname: +model=nn-16x16,+sweep=repro_3x3,seed=range(0,10)
    id: ???
    num: ???
    config_name: config
    env_set: {}
    env_copy: []
    config:
      override_dirname:
        kv_sep: '='
        item_sep: ','
        exclude_keys: []
  runtime:
    version: 1.3.8
    version_base: '1.3'
    cwd: /work/main
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: /work/main/conf
      schema: file
      provider: main
    - path: ''
      schema: structured
      provider: schema
    output_dir: ???
    choices:
      model: nn-16x16
      sweep: repro_3x3
      algo: dqn
      env: 3x3
      arch: nn
      paper: 3x3
      hydra/env: default
      hydra/callbacks: null
      hydra/job_logging: none
      hydra/hydra_logging: none
      hydra/hydra_help: default
      hydra/help: default
      hydra/sweeper: basic
      hydra/launcher: local
      hydra/output: default
  verbose: false
arch:
  name: nn
  backend: fast
  readout: single
circuit: null
layers: null
units:
- 16
- 16
env:
  name: 3x3
  kind: turtlebot
  gym_id: qdrl_torchrl/Turtlebot3x3-v0
  max_episode_steps: 200
  solved_threshold: 10.5
  progress_margin: 0.1
algo:
  eps:
    start: 1.0
    min: 0.1
    factor: 0.99
    every: 250
  buffer_size: 20000
  batch_size: 64
  target_update_every: 100
  gamma: 0.99
  lr:
    nn: 0.001
    input_scale: 0.01
    theta: 0.001
    output_scale: 0.01
  loss: huber
eval:
  every: 100
  episodes: 10
paper_sizes:
  pqc1: 36
  pqc3: 24
seed: null
torch_threads: 1
device: cpu
max_iterations: 50000
init_random_frames: 5000
log_every: 100
checkpoint_every: 1000
progress: auto
out_dir: runs/repro_3x3
run_dir: null
