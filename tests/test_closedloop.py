"""Closed-loop drag-free and pointing control (tqpipe.physics.closedloop; model in docs/physics.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from tqpipe.physics import closedloop as cl
from tqpipe import labels
from tqpipe.config import deep_merge, validate_config

FS = 5.0
HOURS = 6.0
DURATION = HOURS * 3600.0
ORBIT_PERIOD = 3.64 * 86400.0
NRAD = 1e-9
REQ = 10e-9
#: the validated closed_loop section (schema defaults): what the library functions take
CFG = validate_config({})["closed_loop"]


def section(overrides):
    """The validated closed_loop section with ``overrides`` (a partial section) applied."""
    return validate_config({"closed_loop": overrides})["closed_loop"]


def make_psi(duration: float = DURATION, fs: float = FS, amplitude_deg: float = 0.1,
             phases=(0.3, 1.1, 2.0, 0.7, 2.9, 1.6)) -> np.ndarray:
    """±(π/6 + breathing) in MOSA order, a different breathing phase per MOSA."""
    t = np.arange(int(round(duration * fs))) / fs
    sign = np.array([1.0 if labels.is_left(m) else -1.0 for m in labels.MOSAS])
    ph = np.asarray(phases)[:, None]
    return sign[:, None] * (np.pi / 6 + np.deg2rad(amplitude_deg) * np.sin(2 * np.pi * t / ORBIT_PERIOD + ph))


@pytest.fixture(scope="module")
def psi():
    return make_psi()


@pytest.fixture(scope="module")
def runs(psi):
    """6 h of both modes, modulation off (same seed)."""
    return {mode: cl.simulate_jitter(psi, FS, DURATION, mode, False, CFG, seed=11) for mode in cl.MODES}


def welch(x, nperseg=2**14):
    return signal.welch(x, fs=FS, window="hann", nperseg=nperseg, noverlap=nperseg // 2, detrend="linear")


def log_bins(f, *psds, lo, hi, per_decade=10):
    """Average PSDs over the same log-frequency bins (Welch frequencies inside each bin)."""
    edges = 10 ** np.arange(np.log10(lo), np.log10(hi) + 1e-9, 1 / per_decade)
    out = [[] for _ in psds]
    centres = []
    for a, b in zip(edges[:-1], edges[1:]):
        sel = (f >= a) & (f < b)
        if np.count_nonzero(sel) < 2:
            continue
        centres.append(np.sqrt(a * b))
        for o, p in zip(out, psds):
            o.append(p[..., sel].mean(axis=-1))
    return np.array(centres), [np.moveaxis(np.array(o), 0, -1) for o in out]


# ----------------------------------------------------------------------------- geometry
def test_attitude_matrices_are_the_papers():
    single = np.array([[-1, 0, 1, 0], [1 / math.sqrt(3), 0, 1 / math.sqrt(3), 0], [0, 0, 0, 1], [0, -1, 0, 1]])
    sym = np.array([[-1, 0, 1, 0], [1 / math.sqrt(3), 0, 1 / math.sqrt(3), 0], [0, 0.5, 0, 0.5], [0, -0.5, 0, 0.5]])
    np.testing.assert_allclose(cl.attitude_matrix("single"), single, atol=1e-15)
    np.testing.assert_allclose(cl.attitude_matrix("symmetric"), sym, atol=1e-15)


def test_dws_matrix_is_eq_jitter2DWS():
    # full 5-angle matrix of eq:jitter2DWS at the nominal angles, restricted by the mode
    full = np.array([[-0.5, math.sqrt(3) / 2, 0, 0, 0], [0, 0, 1, -1, 0],
                     [0.5, math.sqrt(3) / 2, 0, 0, 0], [0, 0, 1, 0, -1]])
    single = full[:, :4]                                    # Δψ2 = 0
    sym = full[:, :4] + np.outer(full[:, 4], [0, 0, 0, -1])  # Δψ2 = −Δψ1
    np.testing.assert_allclose(cl.dws_matrix("single", math.pi / 6, -math.pi / 6), single, atol=1e-15)
    np.testing.assert_allclose(cl.dws_matrix("symmetric", math.pi / 6, -math.pi / 6), sym, atol=1e-15)


def test_mass_matrices_reaction_and_decoupling():
    jz, jm = 1125.0, 1.55
    _, _, minv_single = cl.mass_matrices("single", CFG)
    _, _, minv_sym = cl.mass_matrices("symmetric", CFG)
    jb = jz - jm  # satellite body without the rotating MOSA
    np.testing.assert_allclose(minv_single[2:, 2:], [[1 / jb, 1 / jb], [1 / jb, 1 / jm + 1 / jb]], rtol=1e-12)
    np.testing.assert_allclose(minv_sym[2:, 2:], [[1 / jz, 0], [0, 1 / (2 * jm)]], rtol=1e-12, atol=1e-18)


# ----------------------------------------------------------------------------- loops
@pytest.mark.parametrize("mode", cl.MODES)
def test_stable_and_margins(mode):
    rho = cl.spectral_radius(mode, CFG, FS)
    assert rho < 1.0
    margins = cl.loop_margins(mode, CFG, FS)
    for loop, m in margins.items():
        assert m["phase_margin_deg"] >= 30.0, (loop, m)
        assert m["gain_margin_db"] > 6.0, (loop, m)
        assert m["lower_gain_margin_db"] < -6.0, (loop, m)
        assert m["crossover_hz"] == pytest.approx(m["crossover_design_hz"], rel=0.05), (loop, m)


@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.filterwarnings("ignore:Badly conditioned filter coefficients")
def test_loop_at_a_time_matches_siso_python_control():
    """Roll is decoupled: its loop-at-a-time transfer equals C·P·z^-1 built by hand."""
    import control as ct

    lk = cl.loop_transfer("single", CFG, FS, "roll")
    c = ct.c2d(ct.ss(cl.controller_tf(583.0, 0.05, 10.0, 10.0)), 1 / FS, "tustin")
    p = ct.c2d(ct.ss([[0, 1], [0, 0]], [[0], [1 / 583.0]], [[1, 0]], 0), 1 / FS, "zoh")
    siso = ct.series(ct.ss(ct.tf([1], [1, 0], 1 / FS)), p, c)  # state-space products stay accurate
    f = np.logspace(-4, np.log10(2.4), 50)
    np.testing.assert_allclose(cl.frequency_response(lk, f)[0, 0], cl.frequency_response(siso, f)[0, 0],
                               rtol=1e-8)
    _gm, pm, *_ = ct.stability_margins(siso)
    assert cl.loop_margins("single", CFG, FS)["roll"]["phase_margin_deg"] == pytest.approx(pm, abs=0.01)


@pytest.mark.parametrize("mode", cl.MODES)
def test_numba_kernel_matches_scipy_dlsim(mode):
    n = 1500
    rng = np.random.default_rng(3)
    w = rng.standard_normal((4, n)) * 1e-7
    w[3] *= 1e-2
    nd = rng.standard_normal((4, n)) * 3e-11
    pos, ua = cl.simulate_satellite(mode, CFG, FS, w, nd, math.pi / 6, -math.pi / 6)
    sys = cl.closed_loop(mode, CFG, FS)
    _, y, _ = signal.dlsim((sys.A, sys.B, sys.C, sys.D, sys.dt), np.vstack([w, nd]).T)
    y = y.T
    for k in range(4):
        np.testing.assert_allclose(pos[k], y[k], rtol=0, atol=1e-9 * np.abs(y[k]).max())
        np.testing.assert_allclose(ua[k], y[12 + k], rtol=0, atol=1e-9 * np.abs(y[12 + k]).max())


# ----------------------------------------------------------------------------- spectra
@pytest.mark.parametrize("mode", cl.MODES)
def test_simulated_asd_matches_closed_loop_transfer_functions(runs, psi, mode):
    ds = runs[mode]
    sc = "2"
    left, right = labels.mosas_of(sc)
    phi_ref, a1, a2 = cl.setpoints(mode, psi[labels.MOSAS.index(left)], psi[labels.MOSAS.index(right)],
                                   math.radians(30.0))
    series = {
        "sc_roll": ds.sc_roll.sel(sc=sc), "sc_pitch": ds.sc_pitch.sel(sc=sc), "sc_yaw": ds.sc_yaw.sel(sc=sc),
        "mosa_yaw_left": ds.mosa_yaw.sel(mosa=left),
        "dws_eta_left": ds.dws_eta.sel(mosa=left), "dws_phi_left": ds.dws_phi.sel(mosa=left),
        "dws_eta_right": ds.dws_eta.sel(mosa=right), "dws_phi_right": ds.dws_phi.sel(mosa=right),
        "dws_eta_measured_left": ds.dws_eta_measured.sel(mosa=left),
        "dws_phi_measured_right": ds.dws_phi_measured.sel(mosa=right),
        "torque_yaw": ds.torque_sc_yaw.sel(sc=sc),
    }
    if mode == "symmetric":
        series["mosa_yaw_right"] = ds.mosa_yaw.sel(mosa=right)
    f, _ = welch(np.zeros(ds.sizes["time"]))
    pred = cl.predicted_asd(f[1:], mode, CFG, FS, float(a1[0]), float(a2[0]))
    for name, da in series.items():
        _, p = welch(da.values)
        fb, (ps, pp) = log_bins(f[1:], p[1:], pred[name] ** 2, lo=1e-3, hi=1.0)
        ratio = np.sqrt(ps / pp)
        assert np.median(ratio) == pytest.approx(1.0, abs=0.15), (name, np.median(ratio))
        assert np.all((ratio > 0.5) & (ratio < 2.0)), (name, ratio)


@pytest.mark.parametrize("mode", cl.MODES)
def test_dws_below_requirement(runs, mode):
    # analytic over the whole band 1e-4–1 Hz (the model's exact stationary spectrum) ...
    f = np.logspace(-4, 0, 200)
    pred = cl.predicted_asd(f, mode, CFG, FS)
    for name in ("dws_eta_left", "dws_phi_left", "dws_eta_right", "dws_phi_right",
                 "dws_eta_measured_left", "dws_phi_measured_left", "dws_eta_measured_right",
                 "dws_phi_measured_right"):
        assert pred[name].max() < REQ, (name, pred[name].max())
    # ... and the simulation (the pipeline's log-binned ASD) where 6 h resolve it
    from tqpipe.spectra import log_asd

    ds = runs[mode]
    for var in ("dws_eta", "dws_phi", "dws_eta_measured", "dws_phi_measured"):
        _, a = log_asd(ds[var].values, FS, fmin=1e-4, fmax=1.0)
        assert a.max() < REQ, var


@pytest.mark.parametrize("mode", cl.MODES)
def test_thruster_dominates_satellite_jitter_low_band(runs, psi, mode):
    quiet = cl.simulate_jitter(psi, FS, DURATION, mode, False, section({"thruster": {"enabled": False}}),
                              seed=11)
    for var in ("sc_roll", "sc_pitch", "sc_yaw"):
        f, p_on = welch(runs[mode][var].values)
        _, p_off = welch(quiet[var].values)
        sel = (f >= 0.01) & (f <= 0.1)
        ratio = np.sqrt(p_on[:, sel].sum(axis=-1) / p_off[:, sel].sum(axis=-1))
        assert np.all(ratio >= 5.0), (var, ratio)


@pytest.mark.parametrize("mode", cl.MODES)
def test_mosa_dominates_dws_yaw_high_band(runs, mode):
    ds = runs[mode]
    actuated = labels.LEFT_MOSAS if mode == "single" else labels.MOSAS
    f, p_sat = welch(ds.sc_yaw.values)
    for mosa in actuated:
        _, p_m = welch(ds.mosa_yaw.sel(mosa=mosa).values)
        sc = labels.receiver(mosa)
        fb, (pm, ps) = log_bins(f, p_m, p_sat[labels.SPACECRAFT.index(sc)], lo=0.1, hi=1.0)
        ratio = np.sqrt(pm / ps)
        assert ratio.min() >= 3.0, (mosa, ratio)


def test_dws_yaw_correlation(runs):
    band = (0.1, 1.0)
    for sc in labels.SPACECRAFT:
        left, right = labels.mosas_of(sc)
        rs = cl.band_correlation(runs["symmetric"].dws_phi_measured.sel(mosa=left).values,
                                 runs["symmetric"].dws_phi_measured.sel(mosa=right).values, FS, band)
        r1 = cl.band_correlation(runs["single"].dws_phi_measured.sel(mosa=left).values,
                                 runs["single"].dws_phi_measured.sel(mosa=right).values, FS, band)
        assert rs <= -0.7, (sc, rs)
        assert abs(r1) <= 0.2, (sc, r1)
    np.testing.assert_allclose(runs["symmetric"].attrs["dws_phi_measured_band_correlation"],
                               [cl.band_correlation(runs["symmetric"].dws_phi_measured.sel(mosa=m).values,
                                                    runs["symmetric"].dws_phi_measured.sel(mosa=labels.adjacent_mosa(m)).values,
                                                    FS, band) for m in labels.LEFT_MOSAS])


def test_single_needs_larger_stroke_and_jitter(runs):
    s, d = runs["single"].attrs, runs["symmetric"].attrs
    assert s["mosa_stroke"] > d["mosa_stroke"]
    assert s["mosa_jitter_rms"] > d["mosa_jitter_rms"]
    # one motor on J_m vs n1 − n2 on 2 J_m: sqrt(2) in rms
    assert s["mosa_jitter_rms"] / d["mosa_jitter_rms"] == pytest.approx(math.sqrt(2), rel=0.1)
    # the rotating MOSA follows the full breathing angle, the symmetric pair half each
    single, sym = runs["single"], runs["symmetric"]
    for sc in labels.SPACECRAFT:
        left, right = labels.mosas_of(sc)
        vertex = single.mosa_setpoint.sel(mosa=left) - single.mosa_setpoint.sel(mosa=right)
        np.testing.assert_allclose(sym.mosa_setpoint.sel(mosa=left) - sym.mosa_setpoint.sel(mosa=right), vertex,
                                   atol=1e-14)
        assert np.ptp(single.mosa_setpoint.sel(mosa=right).values) == 0.0
        np.testing.assert_allclose(np.ptp(single.mosa_setpoint.sel(mosa=left).values), np.ptp(vertex.values),
                                   rtol=1e-9)


# ----------------------------------------------------------------------------- set-points
@pytest.mark.parametrize("mode", cl.MODES)
def test_breathing_is_tracked(mode):
    """Noise off: the loops follow the breathing-driven set-points."""
    dur = 3000.0
    quiet = {"thruster": {"enabled": False}, "mosa_torque": {"enabled": False}, "dws": {"enabled": False}}
    # the real rate (period 3.64 d, ±0.1°): tracked to far below a picoradian
    ds = cl.simulate_jitter(make_psi(dur), FS, dur, mode, False, section(quiet), seed=1)
    assert float(ds.mosa_stroke.max()) > 1e-5
    for var in ("mosa_yaw", "dws_phi", "dws_eta", "sc_yaw"):
        assert np.abs(ds[var].values).max() < 1e-13, var
    assert np.abs(ds.torque_mosa.values).max() > 0  # the loops deliver the set-point torque
    # a 40x faster breathing (period 2 h): error = |S| x set-point motion, removed by feed-forward
    t = np.arange(int(dur * FS)) / FS
    sign = np.array([1.0 if labels.is_left(m) else -1.0 for m in labels.MOSAS])
    fast = sign[:, None] * (np.pi / 6 + np.deg2rad(0.1) * np.sin(2 * np.pi * t / 7200.0 + np.arange(6)[:, None]))
    fb = cl.simulate_jitter(fast, FS, dur, mode, False, section(quiet), seed=1)
    ff = cl.simulate_jitter(fast, FS, dur, mode, False, section({**quiet, "breathing_feedforward": True}), seed=1)
    stroke = float(fb.mosa_stroke.max())
    err_fb = np.abs(fb.mosa_yaw.values).max()
    err_ff = np.abs(ff.mosa_yaw.values).max()
    assert err_fb < 1e-6 * stroke
    assert err_ff < 1e-2 * err_fb


def test_actual_attitude_determination_option(psi):
    a = cl.simulate_jitter(psi[:, :6000], FS, 1200.0, "single", False, section({"attitude_determination": "actual"}),
                           seed=2)
    b = cl.simulate_jitter(psi[:, :6000], FS, 1200.0, "single", False, CFG, seed=2)
    assert a.attrs["closed_loop_spectral_radius"] < 1
    # at 0.1-0.2 deg from nominal the two estimators differ at the 1e-3 level only
    assert np.abs(a.sc_roll - b.sc_roll).max() < 1e-2 * np.abs(b.sc_roll).max()


# ----------------------------------------------------------------------------- modulation
def test_modulation_line_and_requirement(psi, runs):
    cfg = CFG["modulation"]
    amp, fm = cfg["amplitude"], cfg["frequency"]
    for mode in cl.MODES:
        ds = cl.simulate_jitter(psi, FS, DURATION, mode, True, CFG, seed=11)
        t = ds.time.values
        basis = np.stack([np.sin(2 * np.pi * fm * t), np.cos(2 * np.pi * fm * t)], axis=1)
        for mosa in labels.MOSAS:
            for var in ("mosa_yaw", "dws_phi_measured"):
                coef, *_ = np.linalg.lstsq(basis, ds[var].sel(mosa=mosa).values, rcond=None)
                a = math.hypot(*coef)
                assert a == pytest.approx(amp, rel=0.02), (mode, mosa, var, a)
                phase = math.degrees(math.atan2(coef[1], coef[0]))
                expected = cfg["phases"][mosa] + (180.0 if var == "dws_phi_measured" else 0.0)
                assert (phase - expected + 180) % 360 - 180 == pytest.approx(0.0, abs=2.0), (mode, mosa, var)
        # outside the line the DWS readouts keep the requirement; the unmodulated part is unchanged
        for var in ("dws_eta_measured", "dws_phi_measured"):
            f, p = welch(ds[var].values)
            sel = (f >= 1e-3) & (f <= 1.0) & (np.abs(f - fm) > 0.01)
            assert np.sqrt(p[:, sel]).max() < REQ
        np.testing.assert_allclose(ds.sc_roll.values, runs[mode].sc_roll.values, rtol=0, atol=1e-20)
        # reaction torque of the modulated MOSAs on the satellite yaw: J_m (m1+m2)/J_z
        sc = "1"
        left, right = labels.mosas_of(sc)
        ph = np.deg2rad([cfg["phases"][left], cfg["phases"][right]])
        expected = 1.55 / 1125.0 * amp * abs(np.exp(1j * ph[0]) + np.exp(1j * ph[1]))
        coef, *_ = np.linalg.lstsq(basis, ds.sc_yaw.sel(sc=sc).values - runs[mode].sc_yaw.sel(sc=sc).values,
                                   rcond=None)
        assert math.hypot(*coef) == pytest.approx(expected, rel=0.05)


# ----------------------------------------------------------------------------- product
def test_dataset_contract(runs):
    ds = runs["single"]
    assert list(ds.sc.values) == ["1", "2", "3"]
    assert list(ds.mosa.values) == ["12", "23", "31", "13", "32", "21"]
    assert ds.time.values[0] == 0.0 and ds.time.attrs["units"] == "s"
    assert ds.sizes["time"] == int(DURATION * FS)
    for var, dims in {"sc_roll": ("sc", "time"), "sc_pitch": ("sc", "time"), "sc_yaw": ("sc", "time"),
                      "mosa_yaw": ("mosa", "time"), "dws_eta": ("mosa", "time"), "dws_phi": ("mosa", "time"),
                      "dws_eta_measured": ("mosa", "time"), "dws_phi_measured": ("mosa", "time"),
                      "torque_sc_roll": ("sc", "time"), "torque_sc_pitch": ("sc", "time"),
                      "torque_sc_yaw": ("sc", "time"), "torque_mosa": ("mosa", "time")}.items():
        assert ds[var].dims == dims
        assert ds[var].dtype == np.float64
        assert np.all(np.isfinite(ds[var].values))
    for var in ds.variables:
        assert ds[var].attrs.get("units") and ds[var].attrs.get("long_name"), var
    for loop in cl.LOOPS:
        for key in ("gain", "crossover_hz", "crossover_design_hz", "phase_margin_deg", "gain_margin_db",
                    "lower_gain_margin_db"):
            assert f"{loop}_loop_{key}" in ds.attrs
    assert ds.attrs["closed_loop_spectral_radius"] < 1.0
    for key in ("mosa_stroke", "mosa_jitter_rms", "transient_discarded"):
        assert key in ds.attrs
    # the locked MOSA does not move in single mode
    assert not np.any(ds.mosa_yaw.sel(mosa=list(labels.RIGHT_MOSAS)).values)
    # DWS kinematics: eq:jitter2DWS with the actual set-point
    sp = ds.mosa_setpoint.sel(mosa="12")
    np.testing.assert_allclose(ds.dws_eta.sel(mosa="12"),
                               np.cos(sp) * ds.sc_pitch.sel(sc="1") - np.sin(sp) * ds.sc_roll.sel(sc="1"))
    np.testing.assert_allclose(ds.dws_phi.sel(mosa="12"), ds.sc_yaw.sel(sc="1") - ds.mosa_yaw.sel(mosa="12"))


def test_psi_dataarray_is_reordered():
    import xarray as xr

    psi = make_psi(300.0)
    da = xr.DataArray(psi, dims=("mosa", "time"), coords={"mosa": list(labels.MOSAS)})
    shuffled = da.isel(mosa=[3, 0, 5, 1, 4, 2]).transpose("time", "mosa")
    a = cl.simulate_jitter(psi, FS, 300.0, "single", False, CFG, seed=4)
    b = cl.simulate_jitter(shuffled, FS, 300.0, "single", False, CFG, seed=4)
    assert np.array_equal(a.mosa_yaw.values, b.mosa_yaw.values)


def test_reproducible_and_shared_realisations():
    psi = make_psi(1200.0, amplitude_deg=0.0)
    a = cl.simulate_jitter(psi, FS, 1200.0, "symmetric", False, CFG, seed=5)
    b = cl.simulate_jitter(psi, FS, 1200.0, "symmetric", False, CFG, seed=5)
    c = cl.simulate_jitter(psi, FS, 1200.0, "symmetric", False, CFG, seed=6)
    s = cl.simulate_jitter(psi, FS, 1200.0, "single", False, CFG, seed=5)
    for var in a.data_vars:
        assert np.array_equal(a[var].values, b[var].values), var
    assert not np.array_equal(a.sc_roll.values, c.sc_roll.values)
    # roll and pitch loops are identical in both modes: the same thruster and DWS realisations
    assert np.array_equal(a.sc_roll.values, s.sc_roll.values)
    assert np.array_equal(a.sc_pitch.values, s.sc_pitch.values)
    # switching a source off does not change the other streams
    q = cl.simulate_jitter(psi, FS, 1200.0, "symmetric", False, section({"mosa_torque": {"enabled": False}}),
                           seed=5)
    assert np.array_equal(a.sc_roll.values, q.sc_roll.values)


@pytest.mark.parametrize("kwargs, word", [
    ({"mode": "double"}, "mode"),
    ({"psi": np.zeros((5, 600))}, "psi"),
    ({"psi": np.full((6, 600), np.nan)}, "psi"),
    ({"psi": np.zeros((6, 599))}, "psi"),
    ({"fs": 0.0}, "fs"),
    ({"fs": -5.0}, "fs"),
    ({"duration": -1.0}, "duration"),
    ({"modulation": "maybe"}, "modulation"),
    ({"cfg": None}, "cfg"),
    ({"cfg": {"crossover_mosa": 0.1}}, "validated"),   # a partial section: no module defaults to fill it
    ({"seed": -1}, "seed"),
])
def test_bad_input_names_the_argument(kwargs, word):
    args = {"psi": make_psi(120.0), "fs": FS, "duration": 120.0, "mode": "single", "modulation": False,
            "cfg": CFG, "seed": 1}
    args.update(kwargs)
    with pytest.raises(ValueError, match=word.replace(".", r"\.")):
        cl.simulate_jitter(**args)


@pytest.mark.parametrize("overrides, word", [
    ({"crossover_mosa": -0.1}, "closed_loop.crossover_mosa"),
    ({"no_such_key": 1}, "no_such_key"),
    ({"thruster": {"levels": 1}}, "closed_loop.thruster.*levels"),
    ({"lead_ratio": 1.0}, "closed_loop.lead_ratio"),
    ({"modulation": {"phases": {"14": 0.0}}}, "closed_loop.modulation.phases.*14"),
])
def test_bad_closed_loop_values_fail_validation(overrides, word):
    with pytest.raises(ValueError, match=word):
        section(overrides)


def test_partial_sections_keep_schema_defaults():
    c = section({"thruster": {"lever_arm": 2.0}, "modulation": {"phases": {"12": 45.0}}})
    assert c["thruster"] == {"enabled": True, "force_asd": 1e-7, "lever_arm": 2.0}
    assert c["modulation"]["phases"]["12"] == 45.0 and c["modulation"]["phases"]["13"] == 90.0
    assert c == deep_merge(CFG, {"thruster": {"lever_arm": 2.0}, "modulation": {"phases": {"12": 45.0}}})
    assert CFG["thruster"]["lever_arm"] == 1.0


def test_no_closedloop_module_carries_defaults():
    """The schema is the one source of defaults: no closed-loop module keeps a copy."""
    import importlib
    import pkgutil

    names = [m.name for m in pkgutil.iter_modules(cl.__path__)]
    assert {"mechanics", "control", "kernel", "setpoints", "simulate"} <= set(names)
    for name in names:
        mod = importlib.import_module(f"tqpipe.physics.closedloop.{name}")
        for attr, value in vars(mod).items():
            assert "DEFAULT" not in attr.upper(), (name, attr)
            # no mapping holding closed_loop keys (e.g. a renamed defaults dict)
            if isinstance(value, dict) and not attr.startswith("__"):
                assert not set(value) & set(CFG), (name, attr)
        assert not hasattr(mod, "merge_config"), name


def test_noise_only_realisation_is_the_derived_seed():
    """The noise-only product: DWS sensing noise alone, modulation off, seed derived from the
    run seed and the mode only (unchanged from the in-job simulation it replaces)."""
    from tqpipe.rng import stream_rng

    psi = make_psi(300.0)
    got = cl.noise_only_jitter(psi, FS, 300.0, "single", CFG, 7)
    sub = int(stream_rng(7, "noise_gram", "single").integers(2**31))
    assert cl.noise_only_seed(7, "single") == sub != cl.noise_only_seed(7, "symmetric")
    quiet = section({"thruster": {"enabled": False}, "mosa_torque": {"enabled": False}})
    want = cl.simulate_jitter(psi, FS, 300.0, "single", False, quiet, sub, diagnostics=False)
    assert got.attrs["seed"] == sub and got.attrs["modulation"] == "off"
    for var in want.data_vars:
        assert np.array_equal(got[var].values, want[var].values), var
    assert np.any(got.dws_phi_measured.values != got.dws_phi.values)   # the sensing noise is there


def test_figures(tmp_path, runs):
    from tqpipe.plots import jitter

    short = {m: ds.isel(time=slice(0, 20000)) for m, ds in runs.items()}
    for p in (jitter.plot_jitter_timedomain(short["symmetric"], short["single"], tmp_path / "td.png"),
              jitter.plot_jitter_double(short["symmetric"], tmp_path / "double.png", fmin=1e-3),
              jitter.plot_jitter_single(short["single"], tmp_path / "single.png", fmin=1e-3)):
        assert p.stat().st_size > 10_000
    with pytest.raises(ValueError, match="symmetric"):
        jitter.plot_jitter_double(short["single"], tmp_path / "x.png")
