# The learners the delay curve compares in one program: one-step DQN, the delay-shifted n-step
# target (its window starts where the command takes effect) and the paper's filtered target.
name: delay_curve
methods: [one_step, delay_shifted, filtered]
