seeds: [0]
delays: [0.0]
methods: [one_step]
