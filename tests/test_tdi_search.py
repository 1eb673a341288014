"""Second-generation combination search over virtual photon paths (``tqpipe tdi search``)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import yaml

sp = pytest.importorskip("sympy")

from tqpipe.study import channel as one_channel  # noqa: E402
from tqpipe.tdi import Combination, load_catalogue  # noqa: E402
from tqpipe.tdi.combination import inverse_operator  # noqa: E402
from tqpipe.tdi import search as S  # noqa: E402

SHORT = S.ResidualSetup(duration=1800.0)


@pytest.fixture(scope="module")
def cat():
    return load_catalogue()


@pytest.fixture(scope="module")
def r12():
    return S.search(12, setup=SHORT)


@pytest.fixture(scope="module")
def r14():
    return S.search(14, measure=False)


@pytest.fixture(scope="module")
def r16():
    return S.search(16, measure=False)


# ----------------------------------------------------------------------------- the criterion

def _brute_force(length):
    """All closed, balanced, cyclically reduced walks from sc 1 (no meet-in-the-middle)."""
    out = []

    def rec(path):
        if len(path) == length:
            w = tuple(path)
            if S.is_closed(w) and not any(S.link_balance(w)) and not S.is_retrace(w[-1], w[0]):
                out.append(w)
            return
        node = path[-1][1] if path else "1"
        for b in "123":
            if b == node:
                continue
            for s in (1, -1):
                h = (node, b, s)
                if path and S.is_retrace(path[-1], h):
                    continue
                path.append(h)
                rec(path)
                path.pop()

    rec([])
    return sorted(out)


@pytest.mark.parametrize("length", [8, 10])
def test_meet_in_the_middle_enumeration_is_complete(length):
    assert sorted(S.enumerate_walks(length)) == _brute_force(length)


def test_balance_criterion_agrees_with_the_symbolic_check(tdi_algebra):
    """Balanced closed walks cancel lasers (sympy, commuting unequal delays); unbalanced don't."""
    laser_content = tdi_algebra.laser_content
    rng = np.random.default_rng(5)
    balanced = S.enumerate_walks(10)
    for k in rng.choice(len(balanced), 6, replace=False):
        w = balanced[k]
        assert S.is_laser_free_commuting(w)
        assert laser_content(S.walk_combination(w)) == 0, S.path_string(w)
    # closed but unbalanced walks (the Sagnac alpha1, a broken X1, random ones) do not cancel
    unbalanced = [S.parse_path("1321 -1321"), S.parse_path("13121 -12131 -1231")]
    while len(unbalanced) < 8:
        nodes = ["1"]
        signs = []
        for _ in range(9):
            nodes.append(str(rng.choice([c for c in "123" if c != nodes[-1]])))
            signs.append(int(rng.choice([1, -1])))
        if nodes[-1] == "1":
            continue
        nodes.append("1")
        signs.append(1)
        w = tuple((a, b, s) for a, b, s in zip(nodes[:-1], nodes[1:], signs))
        if any(S.is_retrace(w[i], w[(i + 1) % len(w)]) for i in range(len(w))) or not any(S.link_balance(w)):
            continue
        unbalanced.append(w)
    for w in unbalanced:
        assert S.is_closed(w) and not S.is_laser_free_commuting(w)
        assert laser_content(S.walk_combination(w)) != 0, S.path_string(w)
        assert S.commuting_laser_content(S.walk_combination(w))


def test_laser_content_is_one_minus_total_shift(tdi_algebra):
    """Exact telescoping: the laser content of a closed walk is (1 - T_tot) p_start."""
    P, op_symbol, laser_content = tdi_algebra.P, tdi_algebra.op_symbol, tdi_algebra.laser_content
    for p in ("1321 -1321", "13121 -12131 -1231", "121 -13 32 -21 13 -323 31 -12 23 -31"):
        w = S.parse_path(p)
        T = sp.Mul(*[op_symbol(op) for op in S.total_chain(w)])
        got = laser_content(S.walk_combination(w, half_way_shift=False))
        assert sp.simplify(got - (1 - T) * P["1"]) == 0, p


# ----------------------------------------------------------------------------- symmetries

def test_reversal_is_exactly_sign_and_time_shift():
    w = S.parse_path("121 -132 21 -13 32 -21 131 -123 31 -12 23 -31")
    a = S.walk_combination(w, half_way_shift=False)
    b = S.walk_combination(S.reverse_walk(w), half_way_shift=False)
    inv_T = tuple(inverse_operator(op) for op in reversed(S.total_chain(w)))
    assert b == a.left_multiplied(inv_T).scaled(-1)
    assert S.exact_shift_match(b, a) is not None


def test_cyclic_shift_is_a_time_shift_in_the_commuting_limit():
    w = S.parse_path("1212131 -121313121 131")
    key = S.commuting_key(S.walk_combination(w))
    for k in range(len(w)):
        for m in S.RELABELS:
            ww = S.relabel_walk(S.rotate_walk(w, k), m)
            assert S.commuting_key(S.walk_combination(ww)) == key
    # but a different combination has a different key (the check can fail)
    assert S.commuting_key(S.walk_combination(S.parse_path("131212131 -121313121"))) != \
        S.commuting_key(S.walk_combination(S.parse_path("13121 -13121")))


# ----------------------------------------------------------------------------- acceptance

def test_search_finds_the_known_combinations(r12, r14, r16, cat):
    assert r12.known()["C3_12"].match == "exact"
    assert r14.known()["C3_14"].match == "exact"
    k16 = r16.known()
    assert set(k16) == {"X", "C28_16"}
    assert k16["X"].match == "exact" and k16["X"].kind == "michelson"
    assert k16["C28_16"].match == "exact" and k16["C28_16"].kind == "null"
    # an exact match is really the catalogue entry up to sign and a time shift (some relabelling)
    f = k16["C28_16"]
    hits = [S.exact_shift_match(cat["C28_16_r1"], S.walk_combination(S.rotate_walk(S.relabel_walk(w, m), k)))
            for m in S.RELABELS for w in (f.walk, S.reverse_walk(f.walk)) for k in range(16)]
    assert any(h is not None for h in hits)
    # no name without a match
    named = [f for r in (r12, r14, r16) for f in r.found if f.known_as]
    assert sorted(f.known_as for f in named) == ["C28_16", "C3_12", "C3_14", "X"]


def test_counts_are_deterministic(r16):
    again = S.search(16, measure=False)
    assert again.counts == r16.counts
    assert [f.paths for f in again.found] == [f.paths for f in r16.found]
    assert r16.counts["walk_classes"] >= r16.counts["combinations"] > 0


def test_every_reported_16_link_null_and_known_passes_the_symbolic_test(r16, tdi_algebra):
    laser_content = tdi_algebra.laser_content
    report = [f for f in r16.found if f.kind == "null" or f.known_as]
    assert len(report) >= 2
    for f in report:
        assert laser_content(f.combination) == 0, f.paths


def test_all_14_link_classes_pass_the_exact_commuting_check(r14):
    for f in r14.found:
        assert not S.commuting_laser_content(f.combination), f.paths


def test_all_12_link_classes_pass_the_symbolic_test(r12, tdi_algebra):
    laser_content = tdi_algebra.laser_content
    for f in r12.found:
        assert laser_content(f.combination) == 0, f.paths


def test_classification(cat):
    assert S.classify(cat["C3_12_r1"]) == "null"
    assert S.classify(cat["C3_14_r2"]) == "null"
    assert S.classify(cat["C28_16_r3"]) == "null"
    assert S.classify(cat["X"]) == "michelson" and S.classify(cat["Z"]) == "michelson"
    assert S.classify(Combination.from_string("1231321 -1321231")) == "other"  # Sagnac alpha2
    broken = cat["C3_12_r1"] + Combination({"eta_12": [(1.0, ["D_23", "D_32"])]})
    assert S.classify(broken) != "null"
    # symmetric-arm factors of the paper's null channels
    assert sp.simplify(sp.sympify(S.symmetric_factor(cat["C28_16_r1"], "null"))
                       - sp.sympify("(D2**2 - D3**2)/(D2**3*D3)")) == 0


def test_residuals_relative_to_X1(r12, cat):
    meter = S.ResidualMeter(SHORT)
    x2 = meter.measured(cat["X"])
    c28 = meter.measured(cat["C28_16_r1"])
    c312 = r12.known()["C3_12"].residual
    print(f"\nresidual/X1: X {x2:.3g}, C28_16 {c28:.3g}, C3_12 {c312:.3g}")
    assert 1e-5 < x2 < 1e-3           # second-generation floor (physical, breathing d'')
    assert c28 < 1e-3
    assert 1e-3 < c312 < 0.1          # grows with d_ij - d_ji drift
    # first-generation-like 12-link classes sit near X1
    assert max(f.residual for f in r12.found) > 0.5
    # the exact-shift cross-check agrees with the engine evaluation (linear-phase lasers)
    f = r12.known()["C3_12"]
    assert 0.99 < f.shift_residual / f.residual < 1.01
    # drifting alike (d_ij - d_ji constant) removes most of C3_12's residual
    alike = S.ResidualMeter(S.ResidualSetup(duration=1800.0, drift_alike=True))
    assert alike.measured(cat["C3_12_r1"]) < 0.2 * c312


def test_rotations_of_a_class_share_the_residual(cat):
    meter = S.ResidualMeter(SHORT)
    w = S.parse_path("121 -13 32 -21 13 -323 31 -12 23 -31")
    r = [meter.shift(S.rotate_walk(w, k)) for k in (0, 3, 7)]
    assert max(r) / min(r) < 1.05


def test_write_catalogue_roundtrip(r12, tmp_path, tdi_algebra):
    laser_content = tdi_algebra.laser_content
    path = tmp_path / "found.yaml"
    names = S.write_catalogue(r12, path, kinds=None, rotations=True)
    assert len(names) == 4 * len(r12.found)
    cat = load_catalogue(extra=[path])
    raw = yaml.safe_load(path.read_text())["combinations"]
    for f in r12.found:
        assert cat[f.name] == f.combination
        assert raw[f.name]["laser_residual_vs_X1"] == pytest.approx(f.residual, rel=1e-3)
        assert raw[f.name]["kind"] == f.kind
    assert raw[r12.known()["C3_12"].name]["known_as"] == "C3_12"
    assert "C28_16_r1" in cat and "X" in cat  # base catalogue untouched
    # the rotation family is an estimation channel, r1 the class itself
    f = r12.found[0]
    assert cat[f"{f.name}_r1"] == f.combination
    assert one_channel.channel_rotations(f.name, cat) == [f"{f.name}_r{k}" for k in (1, 2, 3)]
    for k in (2, 3):
        assert laser_content(cat[f"{f.name}_r{k}"]) == 0


def test_main_writes_a_loadable_catalogue(tmp_path):
    out = tmp_path / "c12.yaml"
    assert S.main(["--links", "12", "--out", str(out), "--duration", "1800", "--quiet"]) == 0
    raw = yaml.safe_load(out.read_text())["combinations"]
    assert len(raw) == 1 and next(iter(raw.values()))["known_as"] == "C3_12"
    assert set(load_catalogue(extra=[out])) > set(raw)
    with pytest.raises(SystemExit):
        S.main(["--links", "12", "--out", str(out), "--kinds", "zeta"])
    with pytest.raises(ValueError, match="800 samples"):
        S.main(["--links", "12", "--out", str(out), "--duration", "100", "--quiet"])


def test_path_string_roundtrip():
    for p in ("13121 -13121", "121 -13 32 -21 13 -323 31 -12 23 -31", "1212131 -121313121 131"):
        assert S.path_string(S.parse_path(p)) == p
    with pytest.raises(ValueError):
        S.parse_path("121 -31")
    with pytest.raises(ValueError):
        S.enumerate_walks(13)
    assert list(itertools.islice(S.enumerate_walks(4), 1)) == []  # no 4-link laser-free walk


def test_shipped_16_link_catalogue_is_what_the_search_writes(tmp_path):
    """tqpipe/data/tdi_search_16.yaml (the pipeline's path-string channels, packaged) is
    reproducible from `tqpipe tdi search --links 16 --rotations`: the same entries, paths and
    classes exactly, the measured residuals to their printed 4 digits (a value at a rounding
    boundary may flip the last digit with BLAS threading)."""
    from pathlib import Path

    from tqpipe.tdi.catalogue import catalogue_file

    shipped = Path(catalogue_file("tdi_search_16"))
    assert shipped.parent.name == "data" and shipped.is_file()
    out = tmp_path / "again.yaml"
    assert S.main(["--links", "16", "--rotations", "--out", str(out), "--quiet"]) == 0
    again, ship = (yaml.safe_load(p.read_text())["combinations"] for p in (out, shipped))
    assert list(again) == list(ship)
    # short names: the known C28^16 form, then the new nulls by class (S: zero, Z: zeta limit)
    assert [k for k, v in ship.items() if "rotation_of" not in v] == ["C28_16_search", "S16a", "Z16a", "Z16b"]
    assert ship["S16a"]["paths"] == "121 -13 32 -21 13 -321 131 -12 23 -31 12 -231"
    assert ship["S16a_r2"]["rotation_of"] == "S16a" and ship["Z16b"]["equal_arm"] == "zeta"
    assert ship["C28_16_search"]["known_as"] == "C28_16"
    for name, entry in ship.items():
        for key, value in entry.items():
            if isinstance(value, float):
                assert again[name][key] == pytest.approx(value, rel=3e-4), (name, key)
            else:
                assert again[name][key] == value, (name, key)
    cat = load_catalogue(extra=[shipped])
    nulls = {k for k, v in yaml.safe_load(shipped.read_text())["combinations"].items() if "rotation_of" not in v}
    assert len(nulls) == 4
    for name in nulls:
        for member in one_channel.channel_rotations(name, cat):
            assert not S.commuting_laser_content(cat[member]), member


def test_catalogue_names_follow_the_scheme():
    from types import SimpleNamespace as F

    assert [S.sequence_letters(k) for k in (0, 1, 25, 26, 27, 701, 702)] == ["a", "b", "z", "aa", "ab", "zz", "aaa"]
    assert S.class_letter("null", "zero") == "S" and S.class_letter("null", "zeta") == "Z"
    assert S.class_letter("null", "other") == "N" and S.class_letter("michelson", "zero") == "M"
    with pytest.raises(ValueError):
        S.class_letter("sagnac", "zero")
    found = [F(kind="null", equal_arm="zero", links=16, known_as="C28_16"),
             F(kind="null", equal_arm="zero", links=16, known_as=None),
             F(kind="null", equal_arm="zeta", links=16, known_as=None),
             F(kind="null", equal_arm="zeta", links=16, known_as=None),
             F(kind="null", equal_arm="zero", links=14, known_as=None),
             F(kind="null", equal_arm="zero", links=16, known_as="C28_16"),
             F(kind="other", equal_arm="zeta", links=16, known_as=None)]
    assert S.assign_names(found) == ["C28_16_search", "S16a", "Z16a", "Z16b", "S14a", "C28_16_searchb", "O16a"]


def test_residual_meter_needs_no_laser_simulation(cat):
    """First-order residual: X1 itself is 1, the engine evaluation equals the exact shift of a walk."""
    meter = S.ResidualMeter(SHORT)
    assert meter.measured(S.walk_combination(S.parse_path(S.X1_PATH))) == pytest.approx(1.0, rel=1e-12)
    w = S.parse_path("121 -13 32 -21 13 -321 131 -12 23 -31 12 -231")
    assert meter.measured(S.walk_combination(w)) == pytest.approx(meter.shift(w), rel=1e-3)
    assert meter.measured(cat["C3_14_r1"]) > 100 * meter.measured(cat["C28_16_r1"])
    import tqpipe.tdi.search.residuals as R
    import inspect
    assert "testing" not in inspect.getsource(R)
