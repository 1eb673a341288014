# Monte Carlo of the paper's grid: 20 seeds at 6 h for C3_12, C3_14 and C28_16 x the four
# mode/modulation variants x both bands (4 estimate jobs of three channels each + the DWS-bias
# check per seed, 24 estimates per seed, 480 in all). Deep-merged onto config/config.yaml:
#   snakemake --cores 2 --configfile config/monte_carlo_paper.yaml
# Seed rule, shared orbits and outputs as in config/monte_carlo.yaml. A large run (per seed:
# 4 jitter, 2 noise-only jitter if `corrected` is configured, 4 measurement, 4 TDI and 5
# estimate jobs at 6 h; 408 jobs in all with the estimators of config/config.yaml, `snakemake -n`);
# it is not part of CI. Its two-seed version measured 330 s of job time per seed on the 2-core
# development machine, so the 20 seeds need at least an hour of both cores (docs/performance.md).
duration: 21600.0      # s (6 h)

tdi:
  channels: [X, Y, Z, C3_12_r1, C3_12_r2, C3_12_r3, C3_14_r1, C3_14_r2, C3_14_r3, C28_16_r1, C28_16_r2, C28_16_r3]

variants:
  modes: [symmetric, single]
  modulations: ["off", "on"]
  channels: [C3_12, C3_14, C28_16]
  bands: [hf, lf]

figures:
  noise_budget: {variants: [], duration: 3600.0}

monte_carlo:
  enabled: true
  seeds: 20
