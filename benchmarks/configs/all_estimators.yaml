# Benchmark overlay: the reproduction (config/config.yaml, 1 day) with every estimator, i.e.
# one paper-scale seed as the Monte Carlo would run it (target: <= 5 min on 2 cores).
estimation:
  estimators: [ls, corrected, iv, fd]
