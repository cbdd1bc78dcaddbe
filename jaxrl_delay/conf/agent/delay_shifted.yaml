# n-step DQN whose window starts where the command takes effect: rewards t+d .. t+d+n-1.
name: delay_shifted
methods: [delay_shifted]
