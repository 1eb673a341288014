# TDI combinations found by tqpipe.tdi.search (virtual photon paths).
# Load with tqpipe.tdi.load_catalogue(extra=[this file]).  Names {class}{links}{letter}:
# S null vanishing for equal arms (like C28_16), Z null prop. to zeta1 for equal arms,
# N other null, M Michelson-like, O other, D degenerate; letters in search order;
# {known}_search: a known definition; _r1.._r3: rotations; paths: the path string.
# laser_residual_vs_X1: rms of the first-order laser residual (engine, linear-phase
# lasers) relative to X1 (13121 -13121); shift_residual_vs_X1: the same from the exact
# total time shift; both on the analytic reference delays (tqpipe.tdi.search.residuals).
combinations:
  C28_16_search:
    paths: 121 -132 21 -13 32 -21 131 -123 31 -12 23 -31
    half_way_shift: true
    description: 16-link null combination from tqpipe.tdi.search; equals C28_16 (C28_16_r1) up to symmetry, sign and time shift (exact)
    reference: virtual photon path search (Muratore et al. 2020), tqpipe tdi search
    links: 16
    kind: 'null'
    equal_arm: zero
    laser_residual_vs_X1: 4.891e-05
    shift_residual_vs_X1: 4.891e-05
    walk_classes: 1
    known_as: C28_16
    match: exact
    symmetric_arm_factor: 1.0*(D2 - D3)*(D2 + D3)/(D2**3*D3)
  C28_16_search_r1:
    paths: 121 -132 21 -13 32 -21 131 -123 31 -12 23 -31
    half_way_shift: true
    links: 16
    kind: 'null'
    rotation_of: C28_16_search
    n: 0
    description: rotation 0 of C28_16_search = 121 -132 21 -13 32 -21 131 -123 31 -12 23 -31 (reference spacecraft 1)
    laser_residual_vs_X1: 4.891e-05
  C28_16_search_r2:
    paths: 232 -213 32 -21 13 -32 212 -231 12 -23 31 -12
    half_way_shift: true
    links: 16
    kind: 'null'
    rotation_of: C28_16_search
    n: 1
    description: rotation 1 of C28_16_search = 121 -132 21 -13 32 -21 131 -123 31 -12 23 -31 (reference spacecraft 2)
    laser_residual_vs_X1: 4.891e-05
  C28_16_search_r3:
    paths: 313 -321 13 -32 21 -13 323 -312 23 -31 12 -23
    half_way_shift: true
    links: 16
    kind: 'null'
    rotation_of: C28_16_search
    n: 2
    description: rotation 2 of C28_16_search = 121 -132 21 -13 32 -21 131 -123 31 -12 23 -31 (reference spacecraft 3)
    laser_residual_vs_X1: 4.891e-05
  S16a:
    paths: 121 -13 32 -21 13 -321 131 -12 23 -31 12 -231
    half_way_shift: true
    description: 16-link null combination from tqpipe.tdi.search
    reference: virtual photon path search (Muratore et al. 2020), tqpipe tdi search
    links: 16
    kind: 'null'
    equal_arm: zero
    laser_residual_vs_X1: 4.891e-05
    shift_residual_vs_X1: 4.891e-05
    walk_classes: 1
    symmetric_arm_factor: 1.0*(D2 - D3)*(D2 + D3)/(D1*D2**2*D3**2)
  S16a_r1:
    paths: 121 -13 32 -21 13 -321 131 -12 23 -31 12 -231
    half_way_shift: true
    links: 16
    kind: 'null'
    rotation_of: S16a
    n: 0
    description: rotation 0 of S16a = 121 -13 32 -21 13 -321 131 -12 23 -31 12 -231 (reference spacecraft 1)
    laser_residual_vs_X1: 4.891e-05
  S16a_r2:
    paths: 232 -21 13 -32 21 -132 212 -23 31 -12 23 -312
    half_way_shift: true
    links: 16
    kind: 'null'
    rotation_of: S16a
    n: 1
    description: rotation 1 of S16a = 121 -13 32 -21 13 -321 131 -12 23 -31 12 -231 (reference spacecraft 2)
    laser_residual_vs_X1: 4.891e-05
  S16a_r3:
    paths: 313 -32 21 -13 32 -213 323 -31 12 -23 31 -123
    half_way_shift: true
    links: 16
    kind: 'null'
    rotation_of: S16a
    n: 2
    description: rotation 2 of S16a = 121 -13 32 -21 13 -321 131 -12 23 -31 12 -231 (reference spacecraft 3)
    laser_residual_vs_X1: 4.891e-05
  Z16a:
    paths: 12121 -13 32 -21 13 -32123 31 -12 23 -31
    half_way_shift: true
    description: 16-link null combination from tqpipe.tdi.search
    reference: virtual photon path search (Muratore et al. 2020), tqpipe tdi search
    links: 16
    kind: 'null'
    equal_arm: zeta
    laser_residual_vs_X1: 0.04675
    shift_residual_vs_X1: 0.04675
    walk_classes: 1
    symmetric_arm_factor: -1.0*(D1*D3**3 - D2)/(D2*D3)
  Z16a_r1:
    paths: 12121 -13 32 -21 13 -32123 31 -12 23 -31
    half_way_shift: true
    links: 16
    kind: 'null'
    rotation_of: Z16a
    n: 0
    description: rotation 0 of Z16a = 12121 -13 32 -21 13 -32123 31 -12 23 -31 (reference spacecraft 1)
    laser_residual_vs_X1: 0.04675
  Z16a_r2:
    paths: 23232 -21 13 -32 21 -13231 12 -23 31 -12
    half_way_shift: true
    links: 16
    kind: 'null'
    rotation_of: Z16a
    n: 1
    description: rotation 1 of Z16a = 12121 -13 32 -21 13 -32123 31 -12 23 -31 (reference spacecraft 2)
    laser_residual_vs_X1: 0.04675
  Z16a_r3:
    paths: 31313 -32 21 -13 32 -21312 23 -31 12 -23
    half_way_shift: true
    links: 16
    kind: 'null'
    rotation_of: Z16a
    n: 2
    description: rotation 2 of Z16a = 12121 -13 32 -21 13 -32123 31 -12 23 -31 (reference spacecraft 3)
    laser_residual_vs_X1: 0.04675
  Z16b:
    paths: 12132 -21 13 -32 21 -13123 31 -12 23 -31
    half_way_shift: true
    description: 16-link null combination from tqpipe.tdi.search
    reference: virtual photon path search (Muratore et al. 2020), tqpipe tdi search
    links: 16
    kind: 'null'
    equal_arm: zeta
    laser_residual_vs_X1: 0.0468
    shift_residual_vs_X1: 0.0468
    walk_classes: 1
    symmetric_arm_factor: -1.0*(D1*D2*D3 - 1)/D1
  Z16b_r1:
    paths: 12132 -21 13 -32 21 -13123 31 -12 23 -31
    half_way_shift: true
    links: 16
    kind: 'null'
    rotation_of: Z16b
    n: 0
    description: rotation 0 of Z16b = 12132 -21 13 -32 21 -13123 31 -12 23 -31 (reference spacecraft 1)
    laser_residual_vs_X1: 0.0468
  Z16b_r2:
    paths: 23213 -32 21 -13 32 -21231 12 -23 31 -12
    half_way_shift: true
    links: 16
    kind: 'null'
    rotation_of: Z16b
    n: 1
    description: rotation 1 of Z16b = 12132 -21 13 -32 21 -13123 31 -12 23 -31 (reference spacecraft 2)
    laser_residual_vs_X1: 0.0468
  Z16b_r3:
    paths: 31321 -13 32 -21 13 -32312 23 -31 12 -23
    half_way_shift: true
    links: 16
    kind: 'null'
    rotation_of: Z16b
    n: 2
    description: rotation 2 of Z16b = 12132 -21 13 -32 21 -13123 31 -12 23 -31 (reference spacecraft 3)
    laser_residual_vs_X1: 0.0468
