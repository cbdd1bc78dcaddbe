# @package eval
# The held-out records of a learner trained on synthetic motions (experiment=generalisation,
# experiment=delay_curve_held_out): three real records, none of them seen in training or selection.
# The one place these records are named; select another list with held_out=<option>.
records:
  - ${record:RSN879_LANDERS_LCN260.AT2}
  - ${record:RSN879_LANDERS_LCN345.AT2}
  - ${record:RSN6_IMPVALL.I_I-ELC180.AT2}
