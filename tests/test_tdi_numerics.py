"""Numerical TDI engine tests: shifts, interpolation, batches, edges, laser residuals."""

from __future__ import annotations

import numpy as np
import pytest

from tqpipe import labels
from tqpipe.config import section_defaults
from tqpipe.tdi import (Combination, DelayModel, apply_polynomial, apply_regressors, evaluate, load_catalogue,
                        on_carriers, regressor_rows)
from tqpipe.testing import toy

FS = 5.0
REQ_LASER = 0.03e-12  # m/Hz^1/2 (the project's absolute laser-residual target)


def rng(*key):
    return np.random.default_rng(np.random.SeedSequence([2024, *key]))


@pytest.fixture(scope="module")
def cat():
    return load_catalogue()


@pytest.fixture(scope="module")
def short():
    n = int(1800 * FS)
    ltt = toy.toy_delays(n, FS)
    return n, ltt, DelayModel(ltt, FS)


# --------------------------------------------------------------------------- shifts

def test_advancement_is_exact_inverse(short):
    n, ltt, dm = short
    for ij in labels.LINKS:
        ji = labels.reverse(ij)
        for chain in ([f"D_{ji}", f"A_{ij}"], [f"A_{ij}", f"D_{ji}"]):
            tau = dm.nested_shift(chain) / FS
            ok = np.isfinite(tau)
            assert ok.sum() > n - 20
            assert np.max(np.abs(tau[ok])) < 1e-14, chain  # s
    # and an advancement really advances: a_ij(t) = d_ji(t + a_ij(t))
    a = dm.advancement_samples("12") / FS
    t = np.arange(n) / FS
    ok = np.isfinite(a)
    assert np.allclose(a[ok], np.interp(t[ok] + a[ok], t, ltt[labels.LINKS.index("21")]), rtol=0, atol=1e-13)


def test_nested_shift_follows_definition(short):
    """D_a D_b x(t) = x(t - d_a(t) - d_b(t - d_a(t))), leftmost outermost."""
    n, ltt, dm = short
    t = np.arange(n) / FS
    d = {l: (lambda tt, k=k: np.interp(tt, t, ltt[k])) for k, l in enumerate(labels.LINKS)}
    tau = dm.nested_shift(["D_12", "D_23", "D_31"]) / FS
    ref = d["12"](t)
    ref = ref + d["23"](t - ref)
    ref = ref + d["31"](t - ref)
    ok = np.isfinite(tau) & (t > 3)
    assert np.max(np.abs(tau[ok] - ref[ok])) < 1e-12
    # reversed order differs measurably for unequal, time-varying delays
    tau_rev = dm.nested_shift(["D_31", "D_23", "D_12"]) / FS
    assert np.max(np.abs(tau_rev[ok] - tau[ok])) > 1e-9


def test_lagrange_reproduces_polynomials(short):
    n, ltt, dm = short
    t = np.arange(n) / FS
    x = 1.0 + 0.3 * (t / 100) + 0.02 * (t / 100) ** 3
    v, sl = evaluate(Combination({"x": [(1.0, ["D_12", "A_23"])]}), {"x": x}, dm)
    tau = dm.nested_shift(["D_12", "A_23"])[sl] / FS
    tt = t[sl] - tau
    exact = 1.0 + 0.3 * (tt / 100) + 0.02 * (tt / 100) ** 3
    assert np.max(np.abs(v - exact)) < 1e-13


def test_valid_range_is_cut_not_padded(short):
    n, ltt, dm = short
    comb = Combination({"x": [(1.0, ["D_12"])], "y": [(1.0, ["A_21"])]})
    x = rng(1).standard_normal(n)
    v, sl = evaluate(comb, {"x": x, "y": x}, dm, order=31)
    assert v.shape == (sl.stop - sl.start,)
    d = ltt[0].max() * FS
    assert sl.start == int(np.floor(d)) + 1 + 15 or sl.start == int(np.floor(d)) + 15 + 1
    assert n - sl.stop >= int(np.floor(d)) + 16 - 1
    assert np.all(v != 0)


# --------------------------------------------------------------------------- batches

def test_batch_equals_single_rows_and_polynomial_api(short, cat):
    n, ltt, dm = short
    c = cat["C3_14_r1"]
    sig = {m: rng(2, k).standard_normal((4, n)) for k, m in enumerate(c.measurements)}
    vb, slb = evaluate(c, sig, dm)
    for b in range(4):
        v1, sl1 = evaluate(c, {m: s[b] for m, s in sig.items()}, dm)
        assert sl1 == slb
        np.testing.assert_array_equal(v1, vb[b])
    # per-eta polynomial: RX meets P_ij, TX meets P_ij D_ij
    x = rng(3).standard_normal((3, n))
    p = c.polynomial("eta_12")
    rx, s_rx = apply_polynomial(p, x, dm)
    tx, s_tx = apply_polynomial(p, x, dm, append=["D_12"])
    ref_rx, s1 = evaluate(Combination({"eta_12": p}), {"eta_12": x}, dm)
    ref_tx, s2 = evaluate(Combination({"eta_12": p}).compose(
        {"eta_12": Combination({"w": [(1.0, ["D_12"])]})}), {"w": x}, dm)
    np.testing.assert_array_equal(rx, ref_rx)
    np.testing.assert_array_equal(tx, ref_tx)
    assert s_rx == s1 and s_tx == s2


@pytest.mark.parametrize("order", [41, 15])
def test_regressor_kernel_equals_the_laser_kernel(short, cat, order):
    """All rows of every RX/TX term through one weight set per sample (rows innermost) give the
    compensated per-row kernel's values to rounding, on the same valid range."""
    n, ltt, dm = short
    c = cat["C3_14_r2"]
    mosas = [m[4:] for m in c.measurements if m.startswith("eta_")]
    rx = {m: rng(5, k).standard_normal((6, n)) for k, m in enumerate(mosas)}
    tx = {labels.reverse(m): rng(6, k).standard_normal((6, n)) for k, m in enumerate(mosas)}
    got, sl = apply_regressors(c, rx, tx, dm, order=order)
    for m in mosas:
        p = c.polynomial(f"eta_{m}")
        ref_rx, s_rx = apply_polynomial(p, rx[m], dm, order=order)
        ref_tx, s_tx = apply_polynomial(p, tx[labels.reverse(m)], dm, order=order, append=[f"D_{m}"])
        for ref, s_ref, key in ((ref_rx, s_rx, f"rx_{m}"), (ref_tx, s_tx, f"tx_{labels.reverse(m)}")):
            ref = ref[:, sl.start - s_ref.start: sl.stop - s_ref.start]
            assert np.abs(got[key] - ref).max() < 1e-12 * np.abs(ref).max(), key


def test_regressor_rows_lay_out_the_items_in_their_order_with_the_same_bits(short, cat):
    """``regressor_rows`` writes item k into rows k·B … of one array, whatever the item order:
    the same bits as ``apply_regressors`` with its items in another order, zero
    rows for a MOSA whose η the combination lacks, and a bad direction named."""
    n, ltt, dm = short
    c = cat["X"]
    present = [m[4:] for m in c.measurements if m.startswith("eta_")]
    absent = [m for m in labels.MOSAS if m not in present]
    assert absent, "X reads every η: the zero-row case is not exercised"
    signals = {m: rng(7, k).standard_normal((4, n)) for k, m in enumerate(labels.MOSAS)}
    items = [(m, d, signals[m]) for m in reversed(labels.MOSAS) for d in ("tx", "rx")]
    got, sl = regressor_rows(c, items, dm, order=21)
    ref, s_ref = apply_regressors(c, signals, signals, dm, order=21)  # rx items first, then tx
    assert s_ref == sl
    assert got.shape == (4 * len(items), sl.stop - sl.start)
    for k, (m, d, x) in enumerate(items):
        rows = got[4 * k: 4 * (k + 1)]
        ij = labels.reverse(m) if d == "tx" else m
        if ij in absent:
            assert not rows.any(), (m, d)
            continue
        np.testing.assert_array_equal(rows, ref[f"{d}_{m}"])
    with pytest.raises(ValueError, match="regressor '12': direction must be 'rx' or 'tx', got 'up'"):
        regressor_rows(c, [("12", "up", signals["12"])], dm)


# --------------------------------------------------------------------------- bad input

def test_bad_inputs_raise_with_a_message(short, cat):
    n, ltt, dm = short
    bad = ltt.copy()
    bad[3, 100] = np.nan
    with pytest.raises(ValueError, match="delay d_13 has 1 non-finite"):
        DelayModel(bad, FS)
    with pytest.raises(ValueError, match=r"shaped \(6, n\)"):
        DelayModel(ltt[:5], FS)
    x = {f"eta_{m}": np.zeros(40) for m in labels.MOSAS}
    with pytest.raises(ValueError, match="shorter than the longest chain"):
        evaluate(cat["X"], x, ltt[:, :40], FS)
    with pytest.raises(ValueError, match=r"needs measurements \['eta_12'\]"):
        evaluate(cat["X"], {k: v for k, v in x.items() if k != "eta_12"}, ltt[:, :40], FS)
    with pytest.raises(ValueError, match="has 59 samples, the delays have 60"):
        evaluate(Combination({"a": [(1.0, ["D_12"])]}), {"a": np.zeros(59)}, ltt[:, :60], FS)
    with pytest.raises(ValueError, match="odd"):
        evaluate(Combination({"a": [(1.0, ["D_12"])]}), {"a": np.zeros(n)}, dm, order=30)
    with pytest.raises(ValueError, match="NaN"):
        evaluate(Combination({"a": [(1.0, ["D_12"])]}), {"a": np.full(n, np.nan)}, dm)


# --------------------------------------------------------------------------- laser noise

@pytest.fixture(scope="module")
def laser6h():
    n = int(6 * 3600 * FS)
    ltt = toy.toy_delays(n, FS)
    meas, _ = toy.laser_measurements(ltt, FS, rng(10), split=3e-4)
    return ltt, DelayModel(ltt, FS), meas


def _band_max(v, fmin=1e-4, fmax=1.0):
    f, a = toy.residual_asd(v, FS, fmin=fmin, fmax=fmax)
    return f, a


@pytest.mark.slow
def test_laser_residual_X_Y_Z(laser6h, cat):
    ltt, dm, meas = laser6h
    for name in ("X", "Y", "Z"):
        v, sl = evaluate(on_carriers(cat[name]), meas, dm, order=31)
        f, a = _band_max(v)
        print(f"\n{name}: laser residual max {a.max() * 1e12:.4f} pm/Hz^1/2 over {f[0]:.2e}-{f[-1]:.2e} Hz "
              f"(at {f[a.argmax()]:.3g} Hz); cut {sl.start}+{dm.n - sl.stop} samples")
        assert f[0] < 2.2e-4 and f[-1] > 0.8
        assert a.max() < REQ_LASER, name
        # the laser itself is 1e10 above: the test is not vacuous
        fl, al = toy.residual_asd(meas["isi_12"], FS, fmin=1e-3, lowpass=None)
        assert al.min() > 1e4 * REQ_LASER


@pytest.mark.slow
def test_lower_order_fails_the_laser_requirement(laser6h, cat):
    """The requirement is sensitive to the kernel: order 23 misses it near 1 Hz."""
    ltt, dm, meas = laser6h
    v, _ = evaluate(on_carriers(cat["X"]), meas, dm, order=23)
    f, a = _band_max(v)
    assert a.max() > REQ_LASER


@pytest.mark.slow
def test_null_channel_laser_residual_scales_with_drift(cat):
    """C3^12 / C3^14 leave a laser residual linear in the arm-length drift; C28^16 is far below."""
    n = int(4 * 3600 * FS)
    out = {}
    for s in (1.0, 0.5, 0.0):
        ltt = toy.toy_delays(n, FS, drift_scale=s)
        meas, _ = toy.laser_measurements(ltt, FS, rng(20), split=None)
        dm = DelayModel(ltt, FS)
        for name in ("C3_12_r1", "C3_14_r1", "C28_16_r1"):
            v, _ = evaluate(on_carriers(cat[name]), meas, dm)
            f, a = toy.residual_asd(v, FS, fmin=1e-3, fmax=1.0)
            out[name, s] = a
    band = (f > 5e-3) & (f < 0.5)
    for name in ("C3_12_r1", "C3_14_r1"):
        ratio = np.median(out[name, 1.0][band] / out[name, 0.5][band])
        print(f"\n{name}: residual {np.median(out[name, 1.0][band]) * 1e12:.3f} pm/Hz^1/2 (median 5e-3-0.5 Hz), "
              f"drift 1 / drift 0.5 = {ratio:.3f}, drift 0: {np.median(out[name, 0.0][band]) * 1e12:.4f}")
        assert 1.8 < ratio < 2.2
        assert np.median(out[name, 0.0][band]) < 0.05 * np.median(out[name, 1.0][band])
    c28 = np.median(out["C28_16_r1", 1.0][band])
    print(f"C28_16_r1: residual {c28 * 1e12:.4f} pm/Hz^1/2")
    assert c28 < 0.05 * np.median(out["C3_12_r1", 1.0][band])


@pytest.mark.slow
def test_with_orbit_module_delays(cat):
    orbits = pytest.importorskip("tqpipe.physics.orbits")
    if not hasattr(orbits, "simulate_orbits"):
        pytest.skip("tqpipe.physics.orbits.simulate_orbits not available")
    ds = orbits.simulate_orbits(3 * 3600.0, FS, section_defaults("orbit"), 3)
    ltt = ds["ltt"].values + ds["ranging_bias"].values[:, None] * 0  # true delays (biases tested in estimation)
    meas, _ = toy.laser_measurements(ltt, FS, rng(30), split=3e-4)
    v, _ = evaluate(on_carriers(cat["X"]), meas, ltt, FS)
    f, a = _band_max(v, fmin=3e-4)
    print(f"\nX with tqpipe.physics.orbits delays: max {a.max() * 1e12:.4f} pm/Hz^1/2")
    assert a.max() < REQ_LASER
