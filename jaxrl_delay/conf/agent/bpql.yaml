# BPQL (Kim et al., NeurIPS 2023) on SAC: the critic learns on the delay-free state, the actor acts on
# the augmented state. Choose it with its target and observation: agent=bpql methods=delay_shifted
# observe=pending (n steps after the action takes effect: target.n_step; 1 is the paper's).
# SAC's settings otherwise. Every key: jaxrl_delay/learn/bpql.py (BPQLConfig).
defaults:
  - bpql_schema
  - _self_
learning_rate: 1.0e-3  # rl-zoo's Pendulum setting (the library's default is 3e-4)
