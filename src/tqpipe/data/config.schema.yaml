$schema: "https://json-schema.org/draft/2020-12/schema"
title: tqpipe configuration
description: >
  Configuration of the tqpipe workflow. Defaults are filled in from this schema when the
  DAG is built (tqpipe.config.validate_config). A --configfile with only overrides is
  deep-merged onto config/config.yaml.
type: object
additionalProperties: false
properties:
  duration:
    type: number
    exclusiveMinimum: 0
    default: 86400.0
    description: simulated duration (s) after any discarded transient
  fs:
    type: number
    exclusiveMinimum: 0
    default: 5.0
    description: sampling rate (Hz)
  seed:
    type: integer
    minimum: 0
    maximum: 9223372036854775807  # stored as a netCDF int64 attribute
    default: 20250101
    description: root seed; every random stream derives from it by name
  input:
    type: object
    default: {}
    additionalProperties: false
    description: "where the data come from: simulated by tqpipe (default) or imported"
    properties:
      lisainstrument:
        type: [string, "null"]
        default: null
        description: "a lisainstrument 2.x HDF5 file (export_hdf5(..., keep_all=True), no clock noise); the orbit, jitter and measurement rules are replaced by one import rule (docs/lisainstrument.md). fs and duration must be the file's; one variant; no noise-only estimators, sweep or Monte Carlo"
  orbit:
    type: object
    default: {}
    additionalProperties: false
    properties:
      radius: {type: number, exclusiveMinimum: 0, default: 1.0e+8, description: "geocentric orbit semi-major axis (m)"}
      eccentricity: {type: number, minimum: 0, exclusiveMaximum: 1, default: 2.0e-3, description: "orbital eccentricity; 2e-3 gives vertex angles 60 deg +- 0.1 deg"}
      perigee_argument: {type: number, default: 0.0, description: "argument of perigee in the orbital plane from x-tilde (deg)"}
      source_longitude: {type: number, default: 120.4, description: "ecliptic longitude of RX J0806.3+1527 (deg)"}
      source_latitude: {type: number, minimum: -90, maximum: 90, default: -4.7, description: "ecliptic latitude of RX J0806.3+1527 (deg)"}
      initial_phase: {type: number, default: 0.0, description: "kappa_0, mean longitude of spacecraft 1 at t = 0 (deg)"}
      t0: {type: number, default: 0.0, description: "epoch offset of t = 0 (s)"}
      ltt_tolerance: {type: number, minimum: 2.3e-16, default: 1.0e-15, description: "convergence of the light-travel-time iteration (s)"}
      ranging_bias:
        type: object
        default: {}
        additionalProperties: false
        properties:
          distribution: {type: string, enum: [uniform, constant, values], default: uniform}
          magnitude: {type: number, minimum: 0, default: 3.0e-9, description: "bias magnitude (s)"}
          values:
            type: object
            additionalProperties: false
            patternProperties:
              "^(12|23|31|13|32|21)$": {type: number}
  closed_loop:
    type: object
    default: {}
    additionalProperties: false
    description: closed-loop drag-free and pointing control (tqpipe.physics.closedloop)
    properties:
      transient: {type: number, minimum: 0, default: 500.0, description: "simulated before t = 0 and discarded (s)"}
      inertia_sc:
        type: array
        items: {type: number, exclusiveMinimum: 0}
        minItems: 3
        maxItems: 3
        default: [583.0, 583.0, 1125.0]
        description: "satellite inertia about roll, pitch, yaw, MOSAs included (kg m^2)"
      inertia_mosa: {type: number, exclusiveMinimum: 0, default: 1.55, description: "MOSA yaw inertia (kg m^2)"}
      crossover_sc: {type: number, exclusiveMinimum: 0, default: 0.05, description: "roll/pitch/yaw loop crossover (Hz)"}
      crossover_mosa: {type: number, exclusiveMinimum: 0, default: 0.1, description: "MOSA loop crossover (Hz)"}
      lead_ratio: {type: number, exclusiveMinimum: 1, default: 10.0, description: "lead ratio a (pole/zero = a)"}
      integrator_ratio: {type: number, exclusiveMinimum: 0, default: 10.0, description: "crossover / integrator corner"}
      computation_delay: {type: integer, minimum: 0, default: 1, description: "computation delay (samples)"}
      attitude_determination: {type: string, enum: [nominal, actual], default: nominal, description: "paper matrices at psi = +-30 deg (nominal) or exact inverse with the actual psi"}
      locked_opening_angle: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 90, default: 30.0, description: "|opening angle| of the locked MOSA in single mode (deg)"}
      breathing_feedforward: {type: boolean, default: false, description: "feed the breathing set-point torques forward"}
      correlation_band:
        type: array
        items: {type: number, exclusiveMinimum: 0}
        minItems: 2
        maxItems: 2
        default: [0.1, 1.0]
        description: "band of the reported DWS-yaw correlation (Hz)"
      thruster:
        type: object
        default: {}
        additionalProperties: false
        properties:
          enabled: {type: boolean, default: true}
          force_asd: {type: number, minimum: 0, default: 1.0e-7, description: "thruster force noise (N/Hz^1/2)"}
          lever_arm: {type: number, minimum: 0, default: 1.0, description: "effective lever arm (m)"}
      mosa_torque:
        type: object
        default: {}
        additionalProperties: false
        properties:
          enabled: {type: boolean, default: true}
          asd: {type: number, minimum: 0, default: 1.0e-9, description: "MOSA motor torque noise per motor (N m/Hz^1/2)"}
      dws:
        type: object
        default: {}
        additionalProperties: false
        properties:
          enabled: {type: boolean, default: true}
          asd: {type: number, minimum: 0, default: 1.0e-8, description: "DWS angular sensing noise before magnification (rad/Hz^1/2)"}
          magnification: {type: number, exclusiveMinimum: 0, default: 300.0, description: "telescope and imaging magnification M"}
          corner: {type: number, minimum: 0, default: 0.0, description: "1/f corner of the sensing noise (Hz): ASD = asd/M sqrt(1 + corner/f), the 1/f part on its own random streams, in both readouts; 0 = white"}
          f_min: {type: number, exclusiveMinimum: 0, default: 1.0e-5, description: "below it the 1/f part flattens (Hz), as noise.f_min does for the instrument noises"}
          gain_error:
            type: [number, object]
            minimum: -0.5
            maximum: 0.5
            default: 0.0
            additionalProperties: false
            required: ["12", "13", "23", "21", "31", "32"]
            description: "primary readout: measured = (1 + gain_error) true + ...; one value or one per MOSA (the redundant readout stays ideal)"
            properties:
              "12": {type: number, minimum: -0.5, maximum: 0.5}
              "13": {type: number, minimum: -0.5, maximum: 0.5}
              "23": {type: number, minimum: -0.5, maximum: 0.5}
              "21": {type: number, minimum: -0.5, maximum: 0.5}
              "31": {type: number, minimum: -0.5, maximum: 0.5}
              "32": {type: number, minimum: -0.5, maximum: 0.5}
          cross_talk:
            type: [number, object]
            minimum: -0.5
            maximum: 0.5
            default: 0.0
            additionalProperties: false
            required: ["12", "13", "23", "21", "31", "32"]
            description: "primary readout: measured eta += cross_talk true phi, measured phi += cross_talk true eta; one value or one per MOSA"
            properties:
              "12": {type: number, minimum: -0.5, maximum: 0.5}
              "13": {type: number, minimum: -0.5, maximum: 0.5}
              "23": {type: number, minimum: -0.5, maximum: 0.5}
              "21": {type: number, minimum: -0.5, maximum: 0.5}
              "31": {type: number, minimum: -0.5, maximum: 0.5}
              "32": {type: number, minimum: -0.5, maximum: 0.5}
          cubic:
            type: [number, object]
            default: 0.0
            additionalProperties: false
            required: ["12", "13", "23", "21", "31", "32"]
            description: "primary readout: measured += cubic true^3 on each angle (rad^-2); one value or one per MOSA"
            properties:
              "12": {type: number}
              "13": {type: number}
              "23": {type: number}
              "21": {type: number}
              "31": {type: number}
              "32": {type: number}
      modulation:
        type: object
        default: {}
        additionalProperties: false
        properties:
          amplitude: {type: number, minimum: 0, default: 5.0e-10, description: "MOSA yaw set-point modulation amplitude (rad)"}
          frequency: {type: number, exclusiveMinimum: 0, default: 1.0, description: "modulation frequency (Hz)"}
          phases:
            type: object
            additionalProperties: false
            default: {}
            description: "initial phase per MOSA (deg); distinct, quadrature within a satellite (12/13, 23/21, 31/32)"
            properties:
              "12": {type: number, default: 0.0}
              "13": {type: number, default: 90.0}
              "23": {type: number, default: 120.0}
              "21": {type: number, default: 210.0}
              "31": {type: number, default: 240.0}
              "32": {type: number, default: 330.0}
  noise:
    type: object
    default: {}
    additionalProperties: false
    description: >
      Instrument noise sources (tqpipe.physics.noise). Every source has enabled and level (native
      units, given per key); f_knee is the knee of its shape (Hz). All red spectra flatten
      below f_min.
    properties:
      f_min: {type: number, exclusiveMinimum: 0, default: 1.0e-5, description: "flattening frequency of every red noise spectrum (Hz)"}
      laser:
        type: object
        default: {}
        additionalProperties: false
        properties:
          enabled: {type: boolean, default: true}
          level: {type: number, minimum: 0, default: 30.0, description: "laser frequency noise ASD (Hz/Hz^1/2) x sqrt(1+(f_knee/f)^4); six lasers"}
          f_knee: {type: number, minimum: 0, default: 0.004, description: "knee frequency (Hz)"}
      clock:
        type: object
        default: {}
        additionalProperties: false
        properties:
          enabled: {type: boolean, default: true}
          level: {type: number, minimum: 0, default: 7.0e-14, description: "USO fractional-frequency ASD at 1 Hz (1/Hz^1/2) x sqrt(1 Hz/f); three clocks"}
      modulation:
        type: object
        default: {}
        additionalProperties: false
        properties:
          enabled: {type: boolean, default: true}
          level: {type: number, minimum: 0, default: 2.7e-14, description: "sideband modulation fractional-frequency ASD (1/Hz^1/2) x sqrt(1+(f_knee/f)^4)"}
          f_knee: {type: number, minimum: 0, default: 0.004, description: "knee frequency (Hz)"}
      optical:
        type: object
        default: {}
        additionalProperties: false
        properties:
          enabled: {type: boolean, default: true}
          level: {type: number, minimum: 0, default: 2.0e-13, description: "polarisation and stray light, displacement ASD (m/Hz^1/2) x sqrt(1+(f_knee/f)^4)"}
          f_knee: {type: number, minimum: 0, default: 0.004, description: "knee frequency (Hz)"}
      readout_isi_carrier:
        type: object
        default: {}
        additionalProperties: false
        properties:
          enabled: {type: boolean, default: true}
          level: {type: number, minimum: 0, default: 5.0e-13, description: "ISI carrier readout, displacement ASD (m/Hz^1/2) x sqrt(1+(f_knee/f)^4)"}
          f_knee: {type: number, minimum: 0, default: 0.004, description: "knee frequency (Hz)"}
      readout_tmi_carrier:
        type: object
        default: {}
        additionalProperties: false
        properties:
          enabled: {type: boolean, default: true}
          level: {type: number, minimum: 0, default: 1.5e-13, description: "TMI carrier readout, displacement ASD (m/Hz^1/2) x sqrt(1+(f_knee/f)^4)"}
          f_knee: {type: number, minimum: 0, default: 0.004, description: "knee frequency (Hz)"}
      readout_rfi_carrier:
        type: object
        default: {}
        additionalProperties: false
        properties:
          enabled: {type: boolean, default: true}
          level: {type: number, minimum: 0, default: 1.5e-13, description: "RFI carrier readout, displacement ASD (m/Hz^1/2) x sqrt(1+(f_knee/f)^4)"}
          f_knee: {type: number, minimum: 0, default: 0.004, description: "knee frequency (Hz)"}
      readout_isi_sideband:
        type: object
        default: {}
        additionalProperties: false
        properties:
          enabled: {type: boolean, default: true}
          level: {type: number, minimum: 0, default: 7.15e-12, description: "ISI sideband readout, displacement ASD (m/Hz^1/2) x sqrt(1+(f_knee/f)^4)"}
          f_knee: {type: number, minimum: 0, default: 0.004, description: "knee frequency (Hz)"}
      readout_tmi_sideband:
        type: object
        default: {}
        additionalProperties: false
        properties:
          enabled: {type: boolean, default: true}
          level: {type: number, minimum: 0, default: 2.2e-12, description: "TMI sideband readout, displacement ASD (m/Hz^1/2) x sqrt(1+(f_knee/f)^4)"}
          f_knee: {type: number, minimum: 0, default: 0.004, description: "knee frequency (Hz)"}
      readout_rfi_sideband:
        type: object
        default: {}
        additionalProperties: false
        properties:
          enabled: {type: boolean, default: true}
          level: {type: number, minimum: 0, default: 2.2e-12, description: "RFI sideband readout, displacement ASD (m/Hz^1/2) x sqrt(1+(f_knee/f)^4)"}
          f_knee: {type: number, minimum: 0, default: 0.004, description: "knee frequency (Hz)"}
      testmass:
        type: object
        default: {}
        additionalProperties: false
        properties:
          enabled: {type: boolean, default: true}
          level: {type: number, minimum: 0, default: 1.0e-15, description: "test-mass acceleration ASD (m s^-2/Hz^1/2) x sqrt(1+(f_knee/f)^2)"}
          f_knee: {type: number, minimum: 0, default: 1.0e-4, description: "knee frequency (Hz)"}
      backlink:
        type: object
        default: {}
        additionalProperties: false
        properties:
          enabled: {type: boolean, default: true}
          level: {type: number, minimum: 0, default: 3.0e-12, description: "backlink displacement ASD (m/Hz^1/2) x sqrt(1+(f_knee/f)^4); lisainstrument 2.3 default"}
          f_knee: {type: number, minimum: 0, default: 0.002, description: "knee frequency (Hz)"}
  ttl:
    type: object
    default: {}
    additionalProperties: false
    description: TTL coupling (tqpipe.physics.instrument); 6 MOSAs x {rx, tx} x {eta, phi} x {constant, drift} = 48 parameters
    properties:
      enabled: {type: boolean, default: true}
      distribution: {type: string, enum: [uniform], default: uniform, description: "constants uniform within +-magnitude"}
      magnitude: {type: number, minimum: 0, default: 3.0e-3, description: "bound of the constant coefficients (m/rad)"}
      drift_fraction: {type: number, minimum: 0, default: 0.03, description: "|drift| <= drift_fraction x |constant| per day"}
      drift_epoch: {type: string, enum: [start, middle], default: middle, description: "t0 of C(t) = C0 + C1 (t - t0)"}
      quadratic:
        type: object
        default: {}
        additionalProperties: false
        description: "second-order TTL of the true angles, Q_ee eta^2 + Q_pp phi^2 + Q_ep eta phi per MOSA and direction (36 constant coefficients, own random streams ttl_quadratic/...); off: the products are those of the linear model bit for bit"
        properties:
          enabled: {type: boolean, default: false}
          distribution: {type: string, enum: [uniform], default: uniform, description: "coefficients uniform within +-magnitude"}
          magnitude: {type: number, minimum: 0, default: 0.1, description: "bound of the quadratic coefficients (m/rad^2): a lever arm d ~ 0.2 m between rotation centre and beam reference point along the beam gives the piston d (1 - cos theta) ~ (d/2) theta^2"}
  instrument:
    type: object
    default: {}
    additionalProperties: false
    description: Frequency plan and numerics of the measurement simulation (tqpipe.physics.instrument)
    properties:
      laser_offsets:
        type: object
        default: {"12": 0.0, "23": 8.0e+6, "31": -6.0e+6, "13": 7.0e+6, "21": -1.0e+6, "32": 5.0e+6}
        additionalProperties: false
        required: ["12", "23", "31", "13", "32", "21"]
        patternProperties:
          "^(12|23|31|13|32|21)$": {type: number}
        description: laser frequency offsets from the nominal 1064 nm carrier (Hz)
      modulation_frequency:
        type: object
        default: {}
        additionalProperties: false
        properties:
          left: {type: number, exclusiveMinimum: 0, default: 2.4e+9, description: "GHz sideband of the left MOSAs (Hz)"}
          right: {type: number, exclusiveMinimum: 0, default: 2.401e+9, description: "GHz sideband of the right MOSAs (Hz)"}
      delay_order: {type: integer, minimum: 1, maximum: 169, default: 31, description: "odd Lagrange order of the small delayed terms (TX TTL, distant clock)"}
      glitches:
        type: array
        default: []
        description: "readout glitches of the inter-satellite interferometers: each adds a cos^2 pulse of optical path (peak amplitude m, full duration s, starting at time s) to the ISI carrier and sideband of one MOSA (docs/physics.md)"
        items:
          type: object
          additionalProperties: false
          required: [time, mosa, amplitude, duration]
          properties:
            time: {type: number, minimum: 0, description: "start of the pulse (s from the start of the record)"}
            mosa: {type: string, enum: ["12", "23", "31", "13", "32", "21"]}
            amplitude: {type: number, description: "peak optical path (m)"}
            duration: {type: number, exclusiveMinimum: 0, description: "full length of the pulse (s)"}
      gaps:
        type: array
        default: []
        description: "data gaps: nothing is recorded in [start, start + length) s; the measurements are zero there and flagged in their 'valid' mask, which TDI widens by each channel's delays and interpolation stencil, and every estimator masks (docs/estimation.md)"
        items:
          type: object
          additionalProperties: false
          required: [start, length]
          properties:
            start: {type: number, minimum: 0, description: "s from the start of the record"}
            length: {type: number, exclusiveMinimum: 0, description: "s"}
      laser_oversample: {type: integer, minimum: 2, maximum: 64, default: 4, description: "lasers are synthesised band-limited to fs/2 on a grid this much finer and read there at the delayed times"}
      laser_common_below: {type: number, minimum: 0, default: 5.0e-5, description: "lasers share one component below this frequency (Hz) and are independent above; 0 = fully independent"}
      anti_aliasing:
        type: object
        default: {}
        additionalProperties: false
        description: "phasemeter anti-aliasing FIR (Kaiser window) at the physics rate laser_oversample x fs, before decimation to fs"
        properties:
          pass_band: {type: number, exclusiveMinimum: 0, default: 1.1, description: "Hz; flat to the ripple below (covers the 0.1-1 Hz fit band)"}
          stop_band: {type: number, exclusiveMinimum: 0, default: 1.5, description: "Hz; must be <= fs/2. Above it the lasers are attenuated by `attenuation`, where Lagrange interpolation in TDI is no longer exact"}
          attenuation: {type: number, exclusiveMinimum: 20, default: 200.0, description: "dB in the stop band (and 10^(-dB/20) pass-band ripple)"}
  tdi:
    type: object
    default: {}
    additionalProperties: false
    description: TDI stage (tqpipe.tdi)
    properties:
      order: {type: integer, minimum: 1, maximum: 169, default: 41, description: "odd Lagrange order of the signal interpolation (41: fractional-delay error 3e-11 at 1 Hz for fs = 5 Hz, so laser noise leaves < 0.03 pm/Hz^1/2 in X up to 1 Hz)"}
      delay_order: {type: integer, minimum: 1, maximum: 169, default: 5, description: "odd Lagrange order of the nested delay evaluation"}
      channels:
        type: array
        minItems: 1
        uniqueItems: true
        items: {type: string}
        default: [X, Y, Z, C3_12_r1, C3_12_r2, C3_12_r3, C3_14_r1, C3_14_r2, C3_14_r3, C28_16_r1, C28_16_r2, C28_16_r3]
      catalogue_extra:
        type: array
        items: {type: string}
        default: []
        description: "TDI catalogues merged onto tqpipe/data/tdi_catalogue.yaml, in order: the name of a catalogue shipped beside it (tdi_search_16: the 16-link search channels, tqpipe.tdi.catalogue.PACKAGED_CATALOGUES) or the path of a YAML catalogue file (relative to the working directory)"
      clock_correction: {type: string, enum: [auto, "on", "off"], default: "on"}
      reduce_modulation: {type: boolean, default: true, description: "remove right-MOSA modulation noise with the RFI sidebands (tqpipe.tdi.clock)"}
      use_ranging_bias: {type: boolean, default: true, description: "TDI uses ltt + ranging bias (the paper's 3 ns knowledge error)"}
  estimation:
    type: object
    default: {}
    additionalProperties: false
    description: TTL estimation and subtraction (tqpipe.estimation, tqpipe.estimation.subtract)
    properties:
      bands:
        type: object
        default: {hf: [0.1, 1.0], lf: [0.01, 0.1]}
        minProperties: 1
        additionalProperties:
          type: array
          items: {type: number, exclusiveMinimum: 0}
          minItems: 2
          maxItems: 2
        description: "fit bands (Hz) by name; zero-phase band-pass of data and regressors"
      filter_order: {type: integer, minimum: 1, default: 8, description: "Butterworth order of the zero-phase band-pass (per pass)"}
      regressor_order: {type: integer, minimum: 1, maximum: 169, default: 21, description: "odd Lagrange order of the TTL regressors through TDI (slow signals; the data and the true TTL keep tdi.order). 21: the error of theta.R in X is 5e-6 of the noise floor in X over 1e-3-1 Hz with the 1 Hz modulation on, and moves the most precise estimate (fd, modulation on) by 0.003 Fisher sigma; measured per order in docs/estimation.md"}
      edge_tolerance: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 1.0e-6, description: "the seconds discarded at both ends after band-passing are the band-pass's settling time: the last lag where its impulse response exceeds this fraction of its peak (order 8: ~1030 s for 0.01-0.1 Hz, ~100 s for 0.1-1 Hz)"}
      smooth_bins: {type: integer, minimum: 1, default: 64, description: "periodogram bins averaged for the residual spectrum in the covariance"}
      bound_sensing_scales:
        type: object
        default: {}
        additionalProperties: false
        description: "with fd: the DWS sensing-noise scales (over the simulated noise) at which each Cramer-Rao bound's error term is tabulated (bound_error_scaled_asd), the range of results/allocation.csv's sensing axis; log-spaced, s = 1 must be among them (docs/estimation.md#the-dws-allocation)"
        properties:
          low: {type: number, exclusiveMinimum: 0, maximum: 1.0, default: 0.1}
          high: {type: number, minimum: 1.0, default: 10.0}
          points: {type: integer, minimum: 3, default: 41, description: "odd, so that s = 1 is a grid point"}
      gap_ramp_periods: {type: number, exclusiveMinimum: 0, default: 2.0, description: "with instrument.gaps: fd's weight and that of the X, Y, Z series before their ASDs rise from 0 at a gap edge to 1 (cos^2) over this many periods of the lowest frequency each analyses (fd: its band's lower edge; the ASDs: their lowest log bin), so the step the gap leaves in the red noise does not leak into those bins. The band-passed estimators cut the band-pass's settling time at each gap edge instead, as at the series' ends"}
      model: {type: string, enum: [linear, quadratic], default: linear, description: "TTL model fitted: linear = the 48 parameters (constant + drift per MOSA, direction, angle); quadratic = those and 36 constant coefficients of eta^2, phi^2, eta phi of the measured angles per MOSA and direction (84); quadratic supports the ls and iv estimators"}
      estimators:
        type: array
        minItems: 1
        uniqueItems: true
        items: {type: string}
        default: [ls]
        description: "names of tqpipe.estimation.estimators.REGISTRY (checked when the DAG is built). ls: plain least squares (the paper); corrected: LS with E[A^T E] of a noise-only loop simulation removed from the normal matrix; iv: instrumental variables from the redundant DWS readout; fd: frequency-domain GLS (Whittle likelihood) of the raw rotations jointly over estimation.fd.band, band-independent (the same fd estimate is stored in every band product). estimation.subtract_with chooses the one used for the subtraction"
      subtract_with:
        type: [string, "null"]
        default: null
        description: "estimator that drives the subtraction and the headline numbers (estimate, sigma, residual, self-checks); null = the first of estimation.estimators; must be one of estimation.estimators"
      fd:
        type: object
        default: {}
        additionalProperties: false
        description: "the fd estimator (tqpipe.estimation.frequency): taper, rFFT, GLS with the iterated residual cross-spectral matrix of the rotations, errors-in-variables term from the noise-only loop simulation; residual spectra smoothed over estimation.smooth_bins bins"
        properties:
          band:
            type: array
            items: {type: number, exclusiveMinimum: 0}
            minItems: 2
            maxItems: 2
            default: [1.0e-3, 1.0]
            description: "Fourier bins fitted (Hz): the whole usable band; a band-independent estimate. The lower edge is raised to min_cycles/duration for short runs"
          min_cycles: {type: number, exclusiveMinimum: 0, default: 10, description: "cycles of the lowest fitted frequency the run must hold: fd's lower edge is max(band[0], min_cycles/duration) (10: the Tukey taper's leakage and the first smoothing block stay off the fitted bins); a run too short for the upper edge is refused"}
          iterations: {type: integer, minimum: 1, default: 3, description: "noise-spectrum re-estimations (from the residual) after the unweighted start; converged after 3 in the tests"}
          window:
            type: array
            prefixItems: [{type: string}, {type: number}]
            items: false
            minItems: 1
            maxItems: 2
            default: [tukey, 0.1]
            description: "taper of data and regressors as [scipy.signal window name, its parameter if any]; Tukey 0.1 tapers 5 % at each end: variance loss 1.055 for white noise (Hann: 1.94)"
          eiv_correction: {type: boolean, default: true, description: "subtract the errors-in-variables term G from the normal matrix (needs the noise-only jitter product, like corrected); false: plain fd"}
          joint_channels:
            type: array
            uniqueItems: true
            items: {type: string, pattern: "^[A-Za-z][A-Za-z0-9_-]*$"}
            default: []
            description: "further channel families whose rotations are fitted jointly with the estimate's own (its three rotations always are); they must be in tdi.channels"
      combination: {type: string, enum: [ivw, joint], default: ivw, description: "rotation average used for the subtraction: ivw (the paper) or joint GLS with the shared noise"}
      dws_readouts: {type: string, enum: [primary, average], default: primary, description: "DWS angles the regressors and the subtraction are built from: the primary readout (the one the loop uses; the paper) or the mean of the primary and the redundant photodiode, whose sensing noise is independent (1/sqrt(2) of the floor). average leaves no independent readout for the instruments of iv"}
      subtraction: {type: string, enum: [direct, wiener], default: direct, description: "direct: X - theta.R at every frequency (the paper); wiener: also the optimal linear subtraction h(f) = S_TTL/(S_TTL + S_inj), with S_inj from the fitted coefficients and the redundant readout's difference, reported beside the direct one (docs/estimation.md#wiener-subtraction)"}
      asd_band:
        type: array
        items: {type: number, exclusiveMinimum: 0}
        minItems: 2
        maxItems: 2
        default: [1.0e-4, 1.0]
        description: "frequency range (Hz) of residual ASDs and of the pass/fail check"
      self_checks:
        type: object
        default: {}
        additionalProperties: false
        description: "bounds of the fit self-checks (tqpipe.estimation.selfcheck); a fit outside any is fit_ok = false and the claims resting on it UNRELIABLE"
        properties:
          chi2_max: {type: number, exclusiveMinimum: 0, default: 100.0, description: "residual power over the channel's own noise power in the fit band (10x in amplitude)"}
          stationarity_max: {type: number, exclusiveMinimum: 1, default: 3.0, description: "rms of the worst tenth of the fit residual over the median tenth"}
          subtraction_gain_min: {type: number, exclusiveMinimum: 0, default: 1.0, description: "rms of the TTL in X, Y, Z over the rms of its residual, over the ASD band"}
          subtraction_harm_max: {type: number, minimum: 0, maximum: 1, default: 0.05, description: "largest fraction of the ASD band (log frequency) where the subtraction may raise X, Y or Z beyond the ASD scatter (0.05: one 0.1-decade log bin of the 3.2 (6 h) to 3.8 (1 day) resolved decades passes, two fail; an isolated bin can be scatter, 0.2 decade or more is a real degradation)"}
          subtraction_harm_sigma: {type: number, exclusiveMinimum: 0, default: 3.0, description: "a log bin raises the channel where ln(after/before ASD) exceeds this many standard deviations of the ratio of two independent ASD estimates, 1/sqrt(2K) with K the bin's independent periodogram averages"}
          sigma_prior_max: {type: number, exclusiveMinimum: 0, default: 1.0, description: "largest 1-sigma of a TTL constant over the prior half range ttl.magnitude"}
          condition_max: {type: number, exclusiveMinimum: 1, default: 1.0e+8, description: "condition number of the column-scaled design"}
          glitch_max: {type: number, exclusiveMinimum: 1, default: 100.0, description: "largest local power (first difference, over glitch_window) of a TDI series the estimate reads, over its median window's: 100 = a 10x jump in amplitude; stationary noise gives at most 4 (2 h) to 9.5 (1 day)"}
          glitch_window: {type: number, exclusiveMinimum: 0, default: 10.0, description: "window of the glitch check (s): a glitch of about this length or shorter shows at full power"}
  requirement:
    type: object
    default: {}
    additionalProperties: false
    description: "the requirement on the TTL residual in X, Y, Z, in the paper's two readings (docs/requirement.md); every verdict is given in both"
    properties:
      level: {type: number, exclusiveMinimum: 0, default: 3.0e-13, description: "per_link_nsf: single-link allocation (m/Hz^1/2) x NSF in each of the six eta, through the channel"}
      f_knee: {type: number, minimum: 0, default: 4.0e-3, description: "NSF knee of the per-link requirement (Hz); 0 = flat per link"}
      flat_level: {type: number, exclusiveMinimum: 0, default: 3.0e-13, description: "flat: the level in the channel itself (m/Hz^1/2), the paper's literal 0.3 pm/Hz^1/2 in X"}
      convention:
        type: string
        enum: [both, per_link_nsf, flat]
        default: both
        description: "which reading the figures draw and the headline uses: both (default), per_link_nsf or flat; products and claims carry both verdicts either way"
      allocation_days:
        type: array
        items: {type: number, exclusiveMinimum: 0}
        minItems: 1
        default: [1.0, 3.0, 10.0]
        description: "data lengths (days) of results/allocation.csv: the DWS sensing noise, magnification and coefficient magnitude at which the Cramer-Rao residual meets each reading after that much data (tqpipe.study.allocation)"
  gw:
    type: object
    default: {}
    additionalProperties: false
    description: "gravitational-wave signal through the chain (tqpipe.physics.gw, docs/physics.md): the link response of a galactic binary added to the ISI carrier and sideband of every MOSA by the measurement stage, and results/gw.csv (tqpipe.study.gw: leakage into the null channels, shift of the fitted coefficients, amplitude and SNR in X before and after the subtraction). Off: no product changes"
    properties:
      enabled: {type: boolean, default: false}
      galactic_binary:
        type: object
        default: {}
        additionalProperties: false
        description: "monochromatic binary at the geocentre: h+ = A (1 + cos^2 i) cos(2 pi f t + phi0), hx = 2 A cos i sin(2 pi f t + phi0); defaults: RX J0806.3+1527 (HM Cnc) as tabulated by Kupfer et al. 2018 (MNRAS 480, 302) and Huang et al. 2020 (PRD 102, 063021)"
        properties:
          name: {type: string, default: "RX J0806.3+1527"}
          frequency: {type: number, exclusiveMinimum: 0, default: 6.22e-3, description: "GW frequency (Hz), twice the orbital frequency (P = 321.5 s)"}
          amplitude: {type: number, minimum: 0, default: 6.4e-23, description: "A = 2 (G Mc)^(5/3) (pi f)^(2/3) / (c^4 d) (m1 = 0.55, m2 = 0.27 Msun, d = 5 kpc)"}
          inclination: {type: number, minimum: 0, maximum: 180, default: 38.0, description: "iota (deg)"}
          polarization: {type: number, default: 0.0, description: "polarisation angle psi (deg) from the basis (p, q) of tqpipe.physics.gw; not measured for this source"}
          initial_phase: {type: number, default: 0.0, description: "phi0, GW phase at the geocentre at t = 0 (deg)"}
          longitude: {type: ["number", "null"], default: null, description: "ecliptic longitude (deg); null: orbit.source_longitude (TianQin points at RX J0806.3+1527)"}
          latitude: {type: ["number", "null"], minimum: -90, maximum: 90, default: null, description: "ecliptic latitude (deg); null: orbit.source_latitude"}
      report:
        type: object
        default: {}
        additionalProperties: false
        description: "the estimate results/gw.csv compares with and without the signal (one variant, channel family and band; every null channel of tdi.channels for the leakage)"
        properties:
          mode: {type: string, enum: [symmetric, single], default: single}
          modulation: {type: string, enum: ["off", "on"], default: "off"}
          channel: {type: string, default: C3_14}
          band: {type: string, default: hf}
  variants:
    type: object
    default: {}
    additionalProperties: false
    properties:
      modes:
        type: array
        minItems: 1
        uniqueItems: true
        items: {type: string, enum: [symmetric, single]}
        default: [symmetric, single]
      modulations:
        type: array
        minItems: 1
        uniqueItems: true
        items: {type: string, enum: ["off", "on"]}
        default: ["off", "on"]
      channels:
        type: array
        minItems: 1
        uniqueItems: true
        items: {type: string, pattern: "^[A-Za-z][A-Za-z0-9_-]*$"}
        default: [C3_12, C3_14, C28_16]
        description: "null-channel families (rotations r1..r3 combined) or single catalogue entries"
      bands:
        type: array
        minItems: 1
        uniqueItems: true
        items: {type: string}
        default: [hf, lf]
        description: "names of estimation.bands to fit in"
      dws_bias_check:
        type: object
        default: {}
        additionalProperties: false
        description: "claim 7: one variant re-estimated with a constant bias added to every measured DWS angle"
        properties:
          enabled: {type: boolean, default: true}
          bias: {type: number, default: 1.0e-6, description: "rad"}
          mode: {type: string, enum: [symmetric, single], default: single}
          modulation: {type: string, enum: ["off", "on"], default: "off"}
          channel: {type: string, default: C3_14}
          band: {type: string, default: hf}
  sweep:
    type: object
    default: {}
    additionalProperties: false
    description: "one-at-a-time parameter sweep around this config (tqpipe.study.sweep); results/sensitivity.csv"
    properties:
      enabled: {type: boolean, default: false}
      name: {type: string, pattern: "^[A-Za-z][A-Za-z0-9_-]*$", default: sensitivity, description: "results/sweeps/{name}/"}
      parameters:
        type: array
        default: []
        items:
          type: object
          additionalProperties: false
          required: [name, paths]
          properties:
            name: {type: string, pattern: "^[A-Za-z][A-Za-z0-9_]*$", description: "label of the parameter in paths and tables"}
            paths: {type: array, minItems: 1, items: {type: string}, description: "dotted config paths moved together"}
            values: {type: array, minItems: 1, items: {type: number}, description: "absolute values (single path)"}
            factors: {type: array, minItems: 1, items: {type: number, exclusiveMinimum: 0}, description: "multiples of the baseline value"}
      estimates:
        type: array
        uniqueItems: true
        items: {type: string, pattern: "^(symmetric|single)_(off|on)_[A-Za-z][A-Za-z0-9_-]*$"}
        default: [single_off_C3_12, symmetric_off_C3_12, symmetric_off_C3_14, symmetric_off_C28_16, symmetric_on_C3_12]
        description: "{mode}_{modulation}_{channel} estimated at every point (default: the variants the paper's claims are judged on)"
      bands: {type: array, uniqueItems: true, items: {type: string}, default: [], description: "fit bands at every point (default: variants.bands)"}
      estimators:
        type: array
        uniqueItems: true
        items: {type: string}
        default: []
        description: "estimators at the sweep points (default: estimation.estimators); the baseline keeps estimation.estimators"
  monte_carlo:
    type: object
    default: {}
    additionalProperties: false
    description: "Monte Carlo over seeds (tqpipe.study.monte_carlo): the run's variant grid estimated once per seed under results/monte_carlo/seed{seed}/; results/monte_carlo.csv, monte_carlo_pulls.csv, monte_carlo.md"
    properties:
      enabled: {type: boolean, default: false}
      seeds:
        description: "a count N (the seeds are seed + 1, ..., seed + N, from the root seed) or a list of distinct seeds. Each is the seed of the jitter, noise-only jitter, measurement, TDI and estimation stages; the orbits (and their ranging bias) keep the root seed and are shared"
        default: 20
        type: [integer, array]
        minimum: 1         # a count (integers only)
        minItems: 1        # a list (arrays only)
        uniqueItems: true
        items: {type: integer, minimum: 0, maximum: 9223372036854775807}
  figures:
    type: object
    default: {}
    additionalProperties: false
    properties:
      dpi: {type: integer, minimum: 50, maximum: 1200, default: 150}
      noise_budget:
        type: object
        default: {}
        additionalProperties: false
        description: "noise-budget figure: X and C3_12_r1 with each source alone (tqpipe.study.budget)"
        properties:
          variants:
            type: array
            items: {type: string, pattern: "^(symmetric|single)_(off|on)$"}
            default: [symmetric_off]
            description: "mode_modulation variants to draw it for; those the run does not include are skipped"
          duration: {type: number, exclusiveMinimum: 0, default: 21600.0, description: "simulated span per source (s)"}
      channel_comparisons:
        type: object
        default: {}
        description: "figure name -> residual ASDs of several channels' estimates overlaid (one variant and band)"
        additionalProperties:
          type: object
          additionalProperties: false
          required: [variant, band, channels]
          properties:
            variant: {type: string, pattern: "^(symmetric|single)_(off|on)$"}
            band: {type: string}
            channels: {type: array, minItems: 2, uniqueItems: true, items: {type: string}}
