# tqpipe TDI catalogue (docs/stages.md, docs/search.md).  User-extendable: copy an entry, give it a new name.
#
# Format (see tqpipe.tdi.catalogue): each entry under `combinations:` has exactly one of
#   components: {eta_ij: [[coefficient, [operators...]], ...]}   (pytdi component form)
#   paths:      "131212131 -121313121"                         (virtual photon paths)
#   paper:      {i: "1 - D_{j'}D_{j}", i': "...", ...}          (paper notation, sign -1 default)
#   rotate: NAME (+ n: 1|2)   or   reflect: NAME                 (derived entries)
# and optionally scale, description, reference.
#
# Operators (LISA labels): D_ij x(t) = x(t - d_ij(t)); A_ij = exact inverse of D_ji
# (pytdi's "-ij"); a chain [O1, O2, ...] is applied leftmost-outermost, O1(O2(... x)).
# Measurements: eta_ij in the tqpipe/pytdi sign (eta_ij = D_ij p_j - p_i + ...).  The paper
# writes eta with the opposite sign, so the paper's polynomials are stored negated: the
# channel value is then the paper's, and X equals pytdi's X2 (checked in tests).
# Rotations r1, r2, r3: reference spacecraft 1, 2, 3 (cyclic relabelling 1->2->3 applied 0, 1, 2 times).
combinations:
  X:
    description: second-generation Michelson X (paper C_1^16), reference spacecraft 1
    reference: "paper eq:X (negated, see header); equals pytdi X2_ETA"
    components:
      eta_12: [[-1, []], [+1, [D_13, D_31]], [+1, [D_13, D_31, D_12, D_21]], [-1, [D_12, D_21, D_13, D_31, D_13, D_31]]]
      eta_13: [[+1, []], [-1, [D_12, D_21]], [-1, [D_12, D_21, D_13, D_31]], [+1, [D_13, D_31, D_12, D_21, D_12, D_21]]]
      eta_21: [[-1, [D_12]], [+1, [D_13, D_31, D_12]], [+1, [D_13, D_31, D_12, D_21, D_12]], [-1, [D_12, D_21, D_13, D_31, D_13, D_31, D_12]]]
      eta_31: [[+1, [D_13]], [-1, [D_12, D_21, D_13, D_31, D_13]], [+1, [D_13, D_31, D_12, D_21, D_12, D_21, D_13]], [-1, [D_12, D_21, D_13]]]
  Y:
    description: second-generation Michelson Y
    rotate: X
    n: 1
  Z:
    description: second-generation Michelson Z
    rotate: X
    n: 2
  C3_12_r1:
    description: 12-link zeta-like null channel C_3^12, reference spacecraft 1
    reference: "paper eq:zeta_C312 (negated, see header)"
    components:
      eta_13: [[-1, [D_32, D_23, A_31]], [+1, [D_31, A_12, D_23, A_31]]]
      eta_21: [[+1, [D_31, A_12]], [-1, [D_31, A_12, D_23, A_31, D_12]]]
      eta_12: [[-1, [D_31, A_12, D_23, A_31]], [+1, [D_32, D_23, A_31]]]
      eta_23: [[+1, [D_32]], [-1, [D_31, A_12]]]
      eta_31: [[-1, []], [+1, [D_32, D_23, A_31, D_12, A_23]]]
      eta_32: [[+1, []], [-1, [D_32, D_23, A_31, D_12, A_23]]]
  C3_12_r2:
    description: 12-link zeta-like null channel C_3^12, reference spacecraft 2
    rotate: C3_12_r1
    n: 1
  C3_12_r3:
    description: 12-link zeta-like null channel C_3^12, reference spacecraft 3
    rotate: C3_12_r1
    n: 2
  C3_14_r1:
    description: 14-link zeta-like null channel C_3^14, reference spacecraft 1
    reference: "paper eq:zeta_C314 (negated; the stray 'A' in D_i A A_j' read as D_i A_j')"
    components:
      eta_12: [[-1, [D_23, A_31]], [+1, [D_21, D_12, D_23, A_31]], [-1, [D_23, A_31, D_12, A_23, D_31]], [+1, [D_21]]]
      eta_13: [[+1, [D_23, A_31]], [-1, [D_21, D_12, D_23, A_31]]]
      eta_32: [[+1, [D_23, A_31, D_12, A_23]], [-1, [D_21, D_12, D_23, A_31, D_12, A_23]]]
      eta_21: [[+1, []], [-1, [D_23, A_31, D_12, A_23, D_31, D_12]]]
      eta_31: [[-1, [D_23, A_31, D_12, A_23]], [+1, [D_21, D_12, D_23, A_31, D_12, A_23]]]
      eta_23: [[-1, []], [+1, [D_21, D_12]]]
  C3_14_r2:
    description: 14-link zeta-like null channel C_3^14, reference spacecraft 2
    rotate: C3_14_r1
    n: 1
  C3_14_r3:
    description: 14-link zeta-like null channel C_3^14, reference spacecraft 3
    rotate: C3_14_r1
    n: 2
  C28_16_r1:
    description: 16-link null channel C_28^16 (Hartwig & Muratore 2022), reference spacecraft 1
    reference: "Hartwig & Muratore 2022 (pytdi form); equal-arm limit (D2^2 - D3^2) A2^3 A3 zeta1"
    components:
      eta_12: [[+1, [A_12, D_23, A_31]], [-1, [A_13, A_31, D_12, D_23, A_31]], [+1, [A_12, D_23, A_31, D_12, A_23, A_31]], [-1, [A_13, A_31]]]
      eta_32: [[-1, [A_12, D_23, A_31, D_12, A_23]], [+1, [A_13, A_31, D_12, D_23, A_31, D_12, A_23]]]
      eta_23: [[+1, [A_12]], [-1, [A_13, A_31, D_12]]]
      eta_13: [[+1, [A_13, A_31, D_12, D_23, A_31]], [-1, [A_12, D_23, A_31]], [-1, [A_12, D_23, A_31, D_12, A_23, A_31]], [+1, [A_13, A_31]]]
      eta_31: [[+1, [A_13]], [-1, [A_13, A_31, D_12, D_23, A_31, D_12, A_23]]]
      eta_21: [[-1, [A_12]], [+1, [A_12, D_23, A_31, D_12, A_23, A_31, D_12]]]
  C28_16_r2:
    description: 16-link null channel C_28^16, reference spacecraft 2
    rotate: C28_16_r1
    n: 1
  C28_16_r3:
    description: 16-link null channel C_28^16, reference spacecraft 3
    rotate: C28_16_r1
    n: 2
