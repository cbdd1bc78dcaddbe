# The delay curve's eleven delays from 0 to 10 s, 5 seeds (experiment=delay_curve, continuous_curve).
seeds: [0, 1, 2, 3, 4]
delays: [0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0]
