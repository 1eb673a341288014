# Benchmark overlay: the paper's Monte Carlo grid (config/monte_carlo_paper.yaml) with two seeds;
# the 20-seed wall time is extrapolated from its per-seed job time (target: 20 seeds <= 30 min).
monte_carlo:
  seeds: 2
