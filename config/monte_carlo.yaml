# Monte Carlo over seeds: one variant at 6 h, 20 seeds. Deep-merged onto config/config.yaml:
#   snakemake --cores 2 --configfile config/monte_carlo.yaml
# Seeds: monte_carlo.seeds = N gives seed + 1, ..., seed + N (root seed 20250101); a list gives
# those seeds. Each seed redraws the closed-loop disturbances and DWS noise, the noise-only loop,
# the instrument noise and the TTL coefficients; results/orbits.nc (root seed) is shared.
# Outputs: results/monte_carlo.csv, monte_carlo_pulls.csv, monte_carlo.md (also appended to
# claims.md), figures/monte_carlo_residual_*.png; per-seed products in results/monte_carlo/seed{seed}/.
# The headline single-seed products (results/estimates/ ...) are made as without Monte Carlo.
# Estimators: LS (the paper's), corrected, IV and fd, whose pulls the acceptance compares.
duration: 21600.0      # s (6 h)

estimation:
  estimators: [ls, corrected, iv, fd]

tdi:
  channels: [X, Y, Z, C3_14_r1, C3_14_r2, C3_14_r3]

variants:
  modes: [single]
  modulations: ["off"]
  channels: [C3_14]
  bands: [hf, lf]
  dws_bias_check: {enabled: true, mode: single, modulation: "off", channel: C3_14, band: hf}

figures:
  noise_budget: {variants: [], duration: 3600.0}

monte_carlo:
  enabled: true
  seeds: 20
