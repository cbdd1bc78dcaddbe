# The benchmark buildings' delays, 0 to 50 ms, 5 seeds (experiment=benchmark_8story, benchmark_20story).
seeds: [0, 1, 2, 3, 4]
delays: [0.0, 0.01, 0.02, 0.05]
