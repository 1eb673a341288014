# tqpipe — full reproduction of the paper (paper scale: 1 day at 5 Hz, all variants).
# Every key is validated against workflow/schemas/config.schema.yaml; omitted keys take the
# schema defaults. Override with `snakemake --configfile my_overrides.yaml` (deep-merged).
# YAML 1.1 note: write floats with a dot and a signed exponent (1.0e-3, 1.0e+8).
duration: 86400.0      # s
fs: 5.0                # Hz
seed: 20250101

orbit:
  radius: 1.0e+8             # m, TianQin geocentric orbit
  eccentricity: 2.0e-3       # gives vertex angles 60 deg +- 0.1 deg (docs/physics.md, Orbits)
  perigee_argument: 0.0      # deg
  source_longitude: 120.4    # deg, RX J0806.3+1527
  source_latitude: -4.7      # deg
  initial_phase: 0.0         # deg
  t0: 0.0                    # s
  ranging_bias:
    distribution: uniform    # each link uniform within +-magnitude
    magnitude: 3.0e-9        # s

closed_loop:                  # design choices, see docs/physics.md (Closed loop)
  transient: 500.0            # s simulated before t = 0 and discarded
  inertia_sc: [583.0, 583.0, 1125.0]   # kg m^2 roll, pitch, yaw
  inertia_mosa: 1.55          # kg m^2
  crossover_sc: 0.05          # Hz
  crossover_mosa: 0.1         # Hz
  lead_ratio: 10.0
  integrator_ratio: 10.0
  computation_delay: 1        # samples
  attitude_determination: nominal
  thruster: {enabled: true, force_asd: 1.0e-7, lever_arm: 1.0}   # N/Hz^1/2, m
  mosa_torque: {enabled: true, asd: 1.0e-9}                      # N m/Hz^1/2 per motor
  dws: {enabled: true, asd: 1.0e-8, magnification: 300.0}        # rad/Hz^1/2 before M
  modulation:                 # used by the modulation "on" variants
    amplitude: 5.0e-10        # rad
    frequency: 1.0            # Hz
    phases: {"12": 0.0, "13": 90.0, "23": 120.0, "21": 210.0, "31": 240.0, "32": 330.0}   # deg

noise:                        # paper, section "TDI setup"; NSF knee f_knee = 4 mHz
  f_min: 1.0e-5               # Hz, every red spectrum flattens below
  laser:                {enabled: true, level: 30.0}       # Hz/Hz^1/2 x NSF, six lasers
  clock:                {enabled: true, level: 7.0e-14}    # 1/Hz^1/2 x sqrt(1 Hz/f), three USOs
  modulation:           {enabled: true, level: 2.7e-14}    # 1/Hz^1/2 x NSF
  optical:              {enabled: true, level: 2.0e-13}    # m/Hz^1/2 x NSF
  readout_isi_carrier:  {enabled: true, level: 5.0e-13}    # m/Hz^1/2 x NSF
  readout_tmi_carrier:  {enabled: true, level: 1.5e-13}
  readout_rfi_carrier:  {enabled: true, level: 1.5e-13}
  readout_isi_sideband: {enabled: true, level: 7.15e-12}
  readout_tmi_sideband: {enabled: true, level: 2.2e-12}
  readout_rfi_sideband: {enabled: true, level: 2.2e-12}
  testmass:             {enabled: true, level: 1.0e-15}    # m s^-2/Hz^1/2 x sqrt(1+(0.1 mHz/f)^2)
  backlink:             {enabled: false, level: 3.0e-12}   # m/Hz^1/2, lisainstrument 2.3 default; not in the paper's list (docs/physics.md, Noise)

ttl:
  enabled: true
  distribution: uniform       # constants uniform within +-magnitude
  magnitude: 3.0e-3           # m/rad
  drift_fraction: 0.03        # per day, relative to the constant
  drift_epoch: middle

instrument:
  laser_offsets: {"12": 0.0, "23": 8.0e+6, "31": -6.0e+6, "13": 7.0e+6, "21": -1.0e+6, "32": 5.0e+6}  # Hz
  modulation_frequency: {left: 2.4e+9, right: 2.401e+9}                                             # Hz
  delay_order: 31
  laser_oversample: 4
  laser_common_below: 5.0e-5   # Hz, see docs/physics.md, Instrument (float64 dynamic range)
  anti_aliasing: {pass_band: 1.1, stop_band: 1.5, attenuation: 200.0}   # Hz, Hz, dB; phasemeter FIR at laser_oversample x fs

tdi:
  order: 41                   # odd Lagrange order (signals); why 41 and not 31: docs/conventions.md (operators)
  delay_order: 5              # nested delay evaluation
  channels:
    - X
    - Y
    - Z
    - C3_12_r1
    - C3_12_r2
    - C3_12_r3
    - C3_14_r1
    - C3_14_r2
    - C3_14_r3
    - C28_16_r1
    - C28_16_r2
    - C28_16_r3
    - S16a_r1
    - S16a_r2
    - S16a_r3
    - Z16a_r1
    - Z16a_r2
    - Z16a_r3
    - Z16b_r1
    - Z16b_r2
    - Z16b_r3
  # the other 16-link null channels of the combination search, by catalogue name (S16a, Z16a, Z16b; path strings in the file).
  # tdi_search_16 names the catalogue shipped with tqpipe (src/tqpipe/data/tdi_search_16.yaml), written by
  #   tqpipe tdi search --links 16 --rotations --out src/tqpipe/data/tdi_search_16.yaml
  # an entry may also be the path of a catalogue file of your own (relative to the working directory)
  catalogue_extra: [tdi_search_16]
  clock_correction: "on"
  reduce_modulation: true
  use_ranging_bias: true

estimation:
  estimators: [ls, corrected, iv, fd]   # LS (the paper) subtracts; fd carries the Cramér–Rao map (feasibility.csv)
  bands: {hf: [0.1, 1.0], lf: [0.01, 0.1]}   # Hz
  filter_order: 8             # zero-phase Butterworth band-pass
  edge_tolerance: 1.0e-6      # edge discarded = band-pass settling time to this fraction of its impulse-response peak
  smooth_bins: 64             # residual periodogram smoothing for the covariance
  asd_band: [1.0e-4, 1.0]     # Hz, residual ASDs and pass/fail check

requirement:                  # 0.3 pm/Hz^1/2 in the paper's two readings (docs/requirement.md)
  level: 3.0e-13              # m/Hz^1/2 x NSF per link, through the channel (per_link_nsf)
  f_knee: 4.0e-3              # Hz
  flat_level: 3.0e-13         # m/Hz^1/2 in the channel itself (flat)
  convention: both            # what figures draw and the headline uses: both | per_link_nsf | flat

variants:                     # the paper's study: every mode x modulation x channel x band
  modes: [symmetric, single]
  modulations: ["off", "on"]
  channels:                   # null-channel families; S16a, Z16a, Z16b: the other 16-link nulls of the search
    - C3_12
    - C3_14
    - C28_16
    - S16a
    - Z16a
    - Z16b
  bands: [hf, lf]
  dws_bias_check: {enabled: true, bias: 1.0e-6, mode: single, modulation: "off", channel: C3_14, band: hf}

figures:
  dpi: 150
  noise_budget: {variants: [symmetric_off, single_off], duration: 21600.0}   # 6 h per noise source
  channel_comparisons:        # the 16-link family against C3_14 (the paper: "close to C3_14")
    residual_16_link_family:
      variant: symmetric_off
      band: hf
      channels:
        - C3_14
        - C28_16
        - S16a
        - Z16a
        - Z16b
