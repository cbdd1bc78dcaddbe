# n-step targets whose window starts where the command takes effect: rewards t+d .. t+d+n-1.
names: [delay_shifted]
