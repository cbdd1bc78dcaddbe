# One-step DQN and the delay-shifted n-step target side by side: the shift without the filter's shape,
# for envs whose reward has no measurable response filter (Acrobot's sparse reward).
name: shifted
methods: [one_step, delay_shifted]
