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
    default: 20250101
    description: root seed; every random stream derives from it by name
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
      ltt_tolerance: {type: number, exclusiveMinimum: 0, default: 1.0e-15, description: "convergence of the light-travel-time iteration (s)"}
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
  figures:
    type: object
    default: {}
    additionalProperties: false
    properties:
      dpi: {type: integer, minimum: 50, default: 150}
