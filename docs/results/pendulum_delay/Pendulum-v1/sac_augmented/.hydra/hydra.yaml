hydra:
  run:
    dir: outputs/${name}/${hydra.job.override_dirname}
  sweep:
    dir: multirun/${name}
    subdir: ${agent.name}
  launcher:
    _target_: hydra._internal.core_plugins.basic_launcher.BasicLauncher
  sweeper:
    _target_: hydra._internal.core_plugins.basic_sweeper.BasicSweeper
    max_batch_size: null
    params:
      agent: sac,sac_augmented,bpql
  help:
    app_name: jaxrl_delay
    header: '${hydra.help.app_name} is powered by Hydra.

      '
    footer: 'Powered by Hydra (https://hydra.cc)

      Use --hydra-help to view Hydra specific help

      '
    template: "jaxrl_delay: reinforcement learning under action-effect delays, as\
      \ one JAX program.\n\nTrains every (target method x delay x seed) of a grid\
      \ in one vmapped program, evaluates the\ngreedy policies, and writes results.csv\
      \ (one long-form row per run x evaluation set x policy x\nmetric), results.md,\
      \ figures and the resolved config into the run folder.\n\npython -m jaxrl_delay\
      \ [group=option] [key=value ...]      one run (outputs/<name>/<overrides>/)\n\
      python -m jaxrl_delay -m [key=a,b ...]                    a sweep (multirun/<name>/...)\n\
      python -m jaxrl_delay experiment=smoke                     the whole pipeline\
      \ in about a minute\n\nConfig groups (group=option):\n  env            the environment:\
      \ structural (a structure under an earthquake, delays in s; the\n          \
      \       default; env.action=continuous for TD3 and SAC) or gymnax (any gymnax\
      \ env with a\n                 discrete or Box action space: env.id=CartPole-v1,\
      \ Acrobot-v1, Pendulum-v1,\n                 MountainCarContinuous-v0, ...;\
      \ delays in env steps; env.noop_action acts while the\n                 line\
      \ fills)\n  agent          the learner and its target methods. DQN: paper (one-step\
      \ and filtered side by\n                 side), dqn, nstep, delay_shifted, filtered,\
      \ delay_aware (observes the commands in\n                 flight), delay_predicted\
      \ (the Smith predictor's state), safe (abstains where it\n                 cannot\
      \ help), delay_curve. Continuous actions: td3, sac\n  structure      env=structural:\
      \ paper, paper_matched, three_story, custom_sdof\n  ground_motion  env=structural:\
      \ default (embedded synthetic), lucerne260, record (your file), synthetic\n\
      \  grid           the vmapped axes: grid.seeds, grid.delays\n  experiment  \
      \   a whole protocol: smoke, paper, paper_matched, generalisation, delay_curve,\n\
      \                 delay_curve_held_out, classic_control; with -m, a whole study:\n\
      \                 classic_control_cartpole, classic_control_acrobot (one job\
      \ per learner)\nOther nodes: train (train.env_steps or train.episodes, chunks,\
      \ checkpoints), eval (evaluation,\nheld-out records, chance level, LQR and bounds),\
      \ target (n_step, the filter's p, bootstrap,\nscaling), tracking (TensorBoard,\
      \ W&B).\n\n== Options of each group ==\n$APP_CONFIG_GROUPS\n== The config (override\
      \ any key: key=value) ==\n$CONFIG\nHydra's own options: python -m jaxrl_delay\
      \ --hydra-help"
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
    formatters:
      simple:
        format: '[%(asctime)s][HYDRA] %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
    root:
      level: INFO
      handlers:
      - console
    loggers:
      logging_example:
        level: DEBUG
    disable_existing_loggers: false
  job_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][%(name)s][%(levelname)s] - %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
      file:
        class: logging.FileHandler
        formatter: simple
        filename: ${hydra.runtime.output_dir}/${hydra.job.name}.log
    root:
      level: INFO
      handlers:
      - console
      - file
    disable_existing_loggers: false
  env: {}
  mode: MULTIRUN
  searchpath: []
  callbacks: {}
  output_subdir: .hydra
  overrides:
    hydra:
    - hydra.mode=MULTIRUN
    task:
    - agent=sac_augmented
    - experiment=pendulum_delay
  job:
    name: __main__
    chdir: false
    override_dirname: agent=sac_augmented,experiment=pendulum_delay
    id: '1'
    num: 1
    config_name: config
    env_set: {}
    env_copy: []
    config:
      override_dirname:
        kv_sep: '='
        item_sep: ','
        exclude_keys:
        - resume
        - figures
        - hydra.launcher
        - hydra/launcher
        - hydra.sweeper.params
  runtime:
    version: 1.3.8
    version_base: '1.3'
    cwd: /work/pend_study
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: /work/pend_study/conf
      schema: file
      provider: main
    - path: ''
      schema: structured
      provider: schema
    output_dir: /work/pend_study/multirun/pendulum_delay/sac_augmented
    choices:
      experiment: pendulum_delay
      grid: paper
      agent: sac_augmented
      ground_motion: default
      structure: paper_matched
      env: gymnax
      hydra/env: default
      hydra/callbacks: null
      hydra/job_logging: default
      hydra/hydra_logging: default
      hydra/hydra_help: default
      hydra/help: default
      hydra/sweeper: basic
      hydra/launcher: basic
      hydra/output: default
  verbose: false
