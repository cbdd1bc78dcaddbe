seeds: [0]
delays: [0.0]
