# @package eval
# The held-out records of a learner trained on Lucerne 260 (the paper's record, e.g.
# experiment=paper_matched): three real records other than the training one. Add them to a run with
# +held_out=trained_on_lucerne260 (the study's methods, delay_aware and delay_predicted parts do).
# The one place these records are named.
records:
  - ${record:RSN879_LANDERS_LCN345.AT2}
  - ${record:RSN6_IMPVALL.I_I-ELC180.AT2}
  - ${record:elCentro.AT2}
