"""Symbolic checks (sympy): laser cancellation, equal-arm limits, clock telescoping."""

from __future__ import annotations

import pytest

sp = pytest.importorskip("sympy")

from tqpipe import labels  # noqa: E402
from tqpipe.tdi import Combination, check_validity, load_catalogue  # noqa: E402
from tqpipe.tdi.clock import reconstruction  # noqa: E402
from tqpipe.tdi.intervar import eta_set  # noqa: E402


@pytest.fixture(scope="module")
def cat():
    return load_catalogue()


@pytest.mark.parametrize("name", sorted(load_catalogue()))
def test_laser_noise_cancels_exactly_with_commuting_unequal_delays(cat, tdi_algebra, name):
    assert tdi_algebra.laser_content(cat[name]) == 0


def test_the_check_can_fail(tdi_algebra):
    # first-generation X1 does not cancel with unequal commuting delays? it does; a broken X does not
    broken = load_catalogue()["X"] + Combination({"eta_12": [(1e-3, ["D_13"])]})
    assert tdi_algebra.laser_content(broken) != 0


def test_eta_definitions_reduce_to_three_lasers(tdi_algebra):
    """eta from carriers (eq:xi, eq:eta): eta_ij = D_ij p_j - p_i with p_i the left laser."""
    X, apply_poly = tdi_algebra.X, tdi_algebra.apply_poly
    p6 = {m: sp.Symbol(f"P{m}") for m in labels.MOSAS}
    raw = {}
    for ij in labels.MOSAS:
        ji, ik = labels.reverse(ij), labels.adjacent_mosa(ij)
        raw[f"isi_{ij}"] = X[ij] * p6[ji] - p6[ij]
        raw[f"rfi_{ij}"] = p6[ik] - p6[ij]
        raw[f"tmi_{ij}"] = p6[ik] - p6[ij]
    for name, comb in eta_set().items():
        ij = name[-2:]
        expr = sum(apply_poly(poly, raw[m]) for m, poly in comb.items())
        want = X[ij] * p6[labels.left_mosa(ij[1])] - p6[labels.left_mosa(ij[0])]
        assert sp.simplify(expr - want) == 0, name


def _zeta1(sym):
    return Combination({"eta_12": [(1, ["D_23"])], "eta_23": [(1, ["D_31"])], "eta_31": [(1, ["D_12"])],
                        "eta_13": [(-1, ["D_32"])], "eta_32": [(-1, ["D_21"])], "eta_21": [(-1, ["D_13"])]})


@pytest.mark.parametrize("name, factor", [
    ("C3_12_r1", lambda D1, D2, D3: 1 / D3 - D1 / D2),               # (A3 - D1 A2) zeta1
    ("C3_14_r1", lambda D1, D2, D3: (1 - D3**2) / D2),               # (1 - D3^2) A2 zeta1
    ("C28_16_r1", lambda D1, D2, D3: (D2**2 - D3**2) / (D2**3 * D3)),  # (D2^2 - D3^2) A2^3 A3 zeta1
])
def test_equal_arm_limits(cat, tdi_algebra, name, factor):
    """Symmetric arms (d_ij = d_ji): each eta's polynomial equals factor x zeta1's (docs/search.md, classification)."""
    apply_poly = tdi_algebra.apply_poly
    D1, D2, D3 = sp.symbols("D1 D2 D3", positive=True)
    sym = {"23": D1, "32": D1, "31": D2, "13": D2, "12": D3, "21": D3}
    z = _zeta1(sym)
    comb = cat[name]
    f = factor(D1, D2, D3)
    ratios = set()
    for m in labels.MOSAS:
        lhs = apply_poly(comb.polynomial(f"eta_{m}"), 1, sym)
        rhs = apply_poly(z.polynomial(f"eta_{m}"), 1, sym) * f
        s_plus = sp.simplify(lhs - rhs) == 0
        s_minus = sp.simplify(lhs + rhs) == 0
        assert s_plus or s_minus, (name, m)
        ratios.add(+1 if s_plus else -1)
    assert len(ratios) == 1  # one overall sign for all six eta


@pytest.mark.parametrize("name", sorted(load_catalogue()))
def test_clock_validity_and_exact_telescoping(cat, tdi_algebra, name):
    X, Q, apply_poly = tdi_algebra.X, tdi_algebra.Q, tdi_algebra.apply_poly
    comb = cat[name]
    v = check_validity(comb)
    assert v.valid, v.problems
    # R_ij[r = D q_j - q_i] == P_ij q_i (exact for commuting delays; numerically tested too)
    for meas, poly in comb.items():
        i = meas[-2]
        R = reconstruction(poly, i)
        rq = 0
        for key, p in R.items():
            xy = key[-2:]
            rq += apply_poly(p, X[xy] * Q[xy[1]] - Q[xy[0]])
        assert sp.simplify(rq - apply_poly(poly, Q[i])) == 0, (name, meas)


def test_validity_reference_cases(tdi_algebra):
    """Clock validity (docs/clock.md): X1/X2 and alpha2 pass; alpha1 and first-generation zeta do not."""
    assert check_validity(Combination.from_string("12131 -12131"))
    assert check_validity(Combination.from_string("1231321 -1321231"))  # alpha2
    a1 = check_validity(Combination.from_string("1321 -1321"))
    assert not a1 and any("sum to" in p for p in a1.problems)
    z1 = check_validity(_zeta1(tdi_algebra.X))
    assert not z1 and any("not connected" in p for p in z1.problems)
