# Monte Carlo of the claims: 8 seeds at 6 h over every variant the seven claims rest on
# (C3_12, C3_14, C28_16 x the four mode/modulation variants x both bands, and the DWS-bias
# check), with second-order TTL switched on so that claim 7 can be judged (its magnitude, the
# schema's lever-arm value 0.1 m/rad^2, is below any effect on the other claims: Q eta^2 ~ 1e-19 m
# at the nrad jitter). Deep-merged onto config/config.yaml:
#   snakemake --cores 2 --configfile config/monte_carlo_claims.yaml
# Claims 3 and 6 are judged over the seeds with the seed-to-seed spread (docs/claims.md).
duration: 21600.0      # s (6 h)

ttl:
  quadratic: {enabled: true}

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
  seeds: 8
