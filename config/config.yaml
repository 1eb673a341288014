# tqpipe — full reproduction of the paper (paper scale: 1 day at 5 Hz, all variants).
# Every key is validated against workflow/schemas/config.schema.yaml; omitted keys take the
# schema defaults. Override with `snakemake --configfile my_overrides.yaml` (deep-merged).
# YAML 1.1 note: write floats with a dot and a signed exponent (1.0e-3, 1.0e+8).
duration: 86400.0      # s
fs: 5.0                # Hz
seed: 20250101

orbit:
  radius: 1.0e+8             # m, TianQin geocentric orbit
  eccentricity: 2.0e-3       # gives vertex angles 60 deg +- 0.1 deg (DESIGN §4.1)
  perigee_argument: 0.0      # deg
  source_longitude: 120.4    # deg, RX J0806.3+1527
  source_latitude: -4.7      # deg
  initial_phase: 0.0         # deg
  t0: 0.0                    # s
  ranging_bias:
    distribution: uniform    # each link uniform within +-magnitude
    magnitude: 3.0e-9        # s

variants:
  modes: [symmetric, single]
  modulations: ["off", "on"]

figures:
  dpi: 150
