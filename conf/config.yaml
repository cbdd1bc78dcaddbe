# jaxrl_delay: the main job. Every key is checked against jaxrl_delay/run/config.py (the schema).
defaults:
  - schema
  - structure: paper_matched
  - ground_motion: default
  - agent: paper
  - grid: paper
  - _self_
  - optional experiment: null

name: paper_matched

hydra:
  run:
    # Deterministic per command: rerunning the same command finds its checkpoint and resumes.
    dir: outputs/${name}/${hydra.job.override_dirname}
  sweep:
    dir: multirun/${name}
    subdir: ${hydra.job.override_dirname}
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [resume, figures, hydra.launcher, hydra/launcher, hydra.sweeper.params]
