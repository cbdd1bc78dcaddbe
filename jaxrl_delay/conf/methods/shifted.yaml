# One-step and delay-shifted n-step side by side: the shift without the filter's shape, for envs whose
# reward has no measurable response filter (Acrobot's sparse reward).
names: [one_step, delay_shifted]
