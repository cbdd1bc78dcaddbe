# Study part `paper_structure`: the structure exactly as the paper states it (T = 0.1 s, damping
# ratio 0.994), delay 0.
# One job, into multirun/study/paper_structure/:
#   python -m jaxrl_delay -m --config-dir sweeps --config-name study_paper_structure
# Every job of the study, here or on a SLURM cluster: sweeps/_study.yaml.
defaults:
  - _study
  - _self_
name: paper_structure  # the job's folder (hydra.sweep.subdir) and its results' name
hydra:
  sweeper:
    # The job's overrides (written to its .hydra/overrides.yaml; the report shows them).
    params:
      experiment: paper
      grid.seeds: "[0,1,2,3,4,5,6,7,8,9]"
      train.episodes: "400"
      grid.delays: "[0.0]"
      agent.methods: "[one_step,filtered]"
