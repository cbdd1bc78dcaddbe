seeds: [0, 1, 2, 3, 4]
delays: [0.0, 5.0, 10.0]
methods: [one_step, filtered]
