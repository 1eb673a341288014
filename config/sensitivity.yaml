# Sensitivity study: the paper's variants at 6 h, every estimator, the Cramér–Rao map, and a
# one-at-a-time sweep around this baseline. Deep-merged onto config/config.yaml:
#   snakemake --cores 2 --configfile config/sensitivity.yaml
# Outputs: results/sensitivity.csv, results/sensitivity.md (also appended to claims.md),
# results/figures/sensitivity.png and estimator_comparison.png; sweep products under
# results/sweeps/sensitivity/{point}/, where an unaffected stage reuses the baseline's file.
duration: 21600.0      # s (6 h)

tdi:
  channels: [X, Y, Z, C3_12_r1, C3_12_r2, C3_12_r3, C3_14_r1, C3_14_r2, C3_14_r3, C28_16_r1, C28_16_r2, C28_16_r3]

estimation:
  estimators: [ls, corrected, iv, fd]   # LS (the paper) drives the subtraction; the others are compared

variants:
  channels: [C3_12, C3_14, C28_16]

figures:
  noise_budget: {variants: [], duration: 3600.0}

sweep:
  enabled: true
  name: sensitivity
  estimators: [ls, fd]              # the points run the paper's LS and fd (its Fisher matrix gives the Cramér–Rao map); the baseline compares all four
  parameters:
    - {name: dws_noise, paths: [closed_loop.dws.asd], factors: [0.1, 0.3, 1.0]}
    - {name: isi_readout, paths: [noise.readout_isi_carrier.level, noise.readout_isi_sideband.level], factors: [0.2, 1.0]}
    - {name: ttl_magnitude, paths: [ttl.magnitude], values: [3.0e-4, 1.0e-3, 3.0e-3]}   # m/rad: 0.3, 1, 3 mm/rad
    - {name: crossover_sc, paths: [closed_loop.crossover_sc], factors: [0.5, 2.0]}
    - {name: crossover_mosa, paths: [closed_loop.crossover_mosa], factors: [0.5, 2.0]}
    - {name: lever_arm, paths: [closed_loop.thruster.lever_arm], factors: [0.5, 2.0]}
    - {name: duration, paths: [duration], values: [21600.0, 86400.0]}
