# The abstaining SAC correcting the LQG (env=building): agent=sac_lqg_residual, and after training it
# adds its correction only where its critic's advantage over the zero correction (the LQG alone)
# exceeds margin * |Q(zero correction)|; elsewhere the LQG acts alone. The margin, or "never
# correct", is chosen per run on synthetic validation motions by the benchmark's max(J1, J2), never
# on a benchmark record (the `calibrated` block; its `final` block is the greedy residual SAC). Each
# validation draw is played at the benchmark's intensity multiples, so a margin that helps on the
# training distribution's shaking but harms weaker or stronger shaking is not chosen.
defaults:
  - sac_lqg_residual
  - _self_
name: sac_lqg_residual_safe
abstain_margins: [0.0, 0.0001, 0.001, 0.01, 0.1]
validation_motions: 5
validation_intensities: [0.5, 1.0, 1.5]
