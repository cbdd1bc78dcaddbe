# The delay curve's targets in one program: one-step, delay-shifted n-step (its window starts where the
# command takes effect) and the paper's filtered target.
names: [one_step, delay_shifted, filtered]
