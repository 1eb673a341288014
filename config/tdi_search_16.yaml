# TDI combinations found by tqpipe.tdi.search (virtual photon paths).
# Load with tqpipe.tdi.load_catalogue(extra=[this file]).  laser_residual_vs_X1: median
# ASD ratio to first-generation X1 (13121 -13121) on laser-only toy data (5e-3-0.5 Hz).
combinations:
  vp_121_-132_21_-13_32_-21_131_-123_31_-12_23_-31:
    paths: 121 -132 21 -13 32 -21 131 -123 31 -12 23 -31
    half_way_shift: true
    description: 16-link null combination from tqpipe.tdi.search; equals C28_16 (C28_16_r1) up to symmetry, sign and time shift (exact)
    reference: virtual photon path search (Muratore et al. 2020), tqpipe issue 8
    links: 16
    kind: 'null'
    equal_arm: zero
    laser_residual_vs_X1: 4.908e-05
    shift_residual_vs_X1: 4.891e-05
    walk_classes: 1
    known_as: C28_16
    match: exact
    symmetric_arm_factor: 1.0*(D2 - D3)*(D2 + D3)/(D2**3*D3)
  vp_121_-132_21_-13_32_-21_131_-123_31_-12_23_-31_r1:
    paths: 121 -132 21 -13 32 -21 131 -123 31 -12 23 -31
    half_way_shift: true
    links: 16
    kind: 'null'
    rotation_of: vp_121_-132_21_-13_32_-21_131_-123_31_-12_23_-31
    n: 0
    description: rotation 0 of vp_121_-132_21_-13_32_-21_131_-123_31_-12_23_-31 (reference spacecraft 1)
    laser_residual_vs_X1: 4.908e-05
  vp_121_-132_21_-13_32_-21_131_-123_31_-12_23_-31_r2:
    paths: 232 -213 32 -21 13 -32 212 -231 12 -23 31 -12
    half_way_shift: true
    links: 16
    kind: 'null'
    rotation_of: vp_121_-132_21_-13_32_-21_131_-123_31_-12_23_-31
    n: 1
    description: rotation 1 of vp_121_-132_21_-13_32_-21_131_-123_31_-12_23_-31 (reference spacecraft 2)
    laser_residual_vs_X1: 4.908e-05
  vp_121_-132_21_-13_32_-21_131_-123_31_-12_23_-31_r3:
    paths: 313 -321 13 -32 21 -13 323 -312 23 -31 12 -23
    half_way_shift: true
    links: 16
    kind: 'null'
    rotation_of: vp_121_-132_21_-13_32_-21_131_-123_31_-12_23_-31
    n: 2
    description: rotation 2 of vp_121_-132_21_-13_32_-21_131_-123_31_-12_23_-31 (reference spacecraft 3)
    laser_residual_vs_X1: 4.908e-05
  vp_121_-13_32_-21_13_-321_131_-12_23_-31_12_-231:
    paths: 121 -13 32 -21 13 -321 131 -12 23 -31 12 -231
    half_way_shift: true
    description: 16-link null combination from tqpipe.tdi.search
    reference: virtual photon path search (Muratore et al. 2020), tqpipe issue 8
    links: 16
    kind: 'null'
    equal_arm: zero
    laser_residual_vs_X1: 4.909e-05
    shift_residual_vs_X1: 4.891e-05
    walk_classes: 1
    symmetric_arm_factor: 1.0*(D2 - D3)*(D2 + D3)/(D1*D2**2*D3**2)
  vp_121_-13_32_-21_13_-321_131_-12_23_-31_12_-231_r1:
    paths: 121 -13 32 -21 13 -321 131 -12 23 -31 12 -231
    half_way_shift: true
    links: 16
    kind: 'null'
    rotation_of: vp_121_-13_32_-21_13_-321_131_-12_23_-31_12_-231
    n: 0
    description: rotation 0 of vp_121_-13_32_-21_13_-321_131_-12_23_-31_12_-231 (reference spacecraft 1)
    laser_residual_vs_X1: 4.909e-05
  vp_121_-13_32_-21_13_-321_131_-12_23_-31_12_-231_r2:
    paths: 232 -21 13 -32 21 -132 212 -23 31 -12 23 -312
    half_way_shift: true
    links: 16
    kind: 'null'
    rotation_of: vp_121_-13_32_-21_13_-321_131_-12_23_-31_12_-231
    n: 1
    description: rotation 1 of vp_121_-13_32_-21_13_-321_131_-12_23_-31_12_-231 (reference spacecraft 2)
    laser_residual_vs_X1: 4.909e-05
  vp_121_-13_32_-21_13_-321_131_-12_23_-31_12_-231_r3:
    paths: 313 -32 21 -13 32 -213 323 -31 12 -23 31 -123
    half_way_shift: true
    links: 16
    kind: 'null'
    rotation_of: vp_121_-13_32_-21_13_-321_131_-12_23_-31_12_-231
    n: 2
    description: rotation 2 of vp_121_-13_32_-21_13_-321_131_-12_23_-31_12_-231 (reference spacecraft 3)
    laser_residual_vs_X1: 4.909e-05
  vp_12121_-13_32_-21_13_-32123_31_-12_23_-31:
    paths: 12121 -13 32 -21 13 -32123 31 -12 23 -31
    half_way_shift: true
    description: 16-link null combination from tqpipe.tdi.search
    reference: virtual photon path search (Muratore et al. 2020), tqpipe issue 8
    links: 16
    kind: 'null'
    equal_arm: zeta
    laser_residual_vs_X1: 0.04611
    shift_residual_vs_X1: 0.04675
    walk_classes: 1
    symmetric_arm_factor: -1.0*(D1*D3**3 - D2)/(D2*D3)
  vp_12121_-13_32_-21_13_-32123_31_-12_23_-31_r1:
    paths: 12121 -13 32 -21 13 -32123 31 -12 23 -31
    half_way_shift: true
    links: 16
    kind: 'null'
    rotation_of: vp_12121_-13_32_-21_13_-32123_31_-12_23_-31
    n: 0
    description: rotation 0 of vp_12121_-13_32_-21_13_-32123_31_-12_23_-31 (reference spacecraft 1)
    laser_residual_vs_X1: 0.04611
  vp_12121_-13_32_-21_13_-32123_31_-12_23_-31_r2:
    paths: 23232 -21 13 -32 21 -13231 12 -23 31 -12
    half_way_shift: true
    links: 16
    kind: 'null'
    rotation_of: vp_12121_-13_32_-21_13_-32123_31_-12_23_-31
    n: 1
    description: rotation 1 of vp_12121_-13_32_-21_13_-32123_31_-12_23_-31 (reference spacecraft 2)
    laser_residual_vs_X1: 0.04611
  vp_12121_-13_32_-21_13_-32123_31_-12_23_-31_r3:
    paths: 31313 -32 21 -13 32 -21312 23 -31 12 -23
    half_way_shift: true
    links: 16
    kind: 'null'
    rotation_of: vp_12121_-13_32_-21_13_-32123_31_-12_23_-31
    n: 2
    description: rotation 2 of vp_12121_-13_32_-21_13_-32123_31_-12_23_-31 (reference spacecraft 3)
    laser_residual_vs_X1: 0.04611
  vp_12132_-21_13_-32_21_-13123_31_-12_23_-31:
    paths: 12132 -21 13 -32 21 -13123 31 -12 23 -31
    half_way_shift: true
    description: 16-link null combination from tqpipe.tdi.search
    reference: virtual photon path search (Muratore et al. 2020), tqpipe issue 8
    links: 16
    kind: 'null'
    equal_arm: zeta
    laser_residual_vs_X1: 0.04616
    shift_residual_vs_X1: 0.0468
    walk_classes: 1
    symmetric_arm_factor: -1.0*(D1*D2*D3 - 1)/D1
  vp_12132_-21_13_-32_21_-13123_31_-12_23_-31_r1:
    paths: 12132 -21 13 -32 21 -13123 31 -12 23 -31
    half_way_shift: true
    links: 16
    kind: 'null'
    rotation_of: vp_12132_-21_13_-32_21_-13123_31_-12_23_-31
    n: 0
    description: rotation 0 of vp_12132_-21_13_-32_21_-13123_31_-12_23_-31 (reference spacecraft 1)
    laser_residual_vs_X1: 0.04616
  vp_12132_-21_13_-32_21_-13123_31_-12_23_-31_r2:
    paths: 23213 -32 21 -13 32 -21231 12 -23 31 -12
    half_way_shift: true
    links: 16
    kind: 'null'
    rotation_of: vp_12132_-21_13_-32_21_-13123_31_-12_23_-31
    n: 1
    description: rotation 1 of vp_12132_-21_13_-32_21_-13123_31_-12_23_-31 (reference spacecraft 2)
    laser_residual_vs_X1: 0.04616
  vp_12132_-21_13_-32_21_-13123_31_-12_23_-31_r3:
    paths: 31321 -13 32 -21 13 -32312 23 -31 12 -23
    half_way_shift: true
    links: 16
    kind: 'null'
    rotation_of: vp_12132_-21_13_-32_21_-13123_31_-12_23_-31
    n: 2
    description: rotation 2 of vp_12132_-21_13_-32_21_-13123_31_-12_23_-31 (reference spacecraft 3)
    laser_residual_vs_X1: 0.04616
