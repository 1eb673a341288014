# Benchmark overlay: the Monte Carlo of the config before it, with a single seed.
monte_carlo:
  seeds: 1
