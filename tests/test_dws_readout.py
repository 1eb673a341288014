"""The DWS readout beyond white noise (closed_loop.dws: corner, gain_error, cross_talk, cubic;
tqpipe.physics.closedloop.readout; model and measured numbers in docs/physics.md, "Closed loop").

Each option: a controlled case where it must change the loop, the estimate or the residual,
and the default case where it must change nothing (the white, linear readout, bit for bit).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from tqpipe import labels
from tqpipe.config import ConfigError, validate_config
from tqpipe.dag.validate import check_config
from tqpipe.physics import closedloop as cl
from tqpipe.physics.closedloop import readout as ro
from tqpipe.physics.closedloop import simulate as clsim
from tqpipe.rng import stream_rng

FS = 5.0
CFG = validate_config({})["closed_loop"]
NPERSEG = 2**12
DECADES = ((1e-3, 1e-2), (1e-2, 1e-1), (1e-1, 1.0))
#: per-MOSA response errors of the controlled cases (distinct, both signs: the MOSA mapping counts)
GAINS = {"12": 0.05, "13": -0.03, "23": 0.02, "21": 0.04, "31": -0.05, "32": 0.01}
CROSS = {"12": 0.03, "13": -0.02, "23": 0.04, "21": -0.01, "31": 0.02, "32": -0.04}


def section(dws=None, **other):
    return validate_config({"closed_loop": {**other, **({"dws": dws} if dws else {})}})["closed_loop"]


def fixed_psi(duration: float) -> np.ndarray:
    """±30° on every MOSA: the loop is exactly the LTI model of :func:`cl.closed_loop`."""
    sign = np.array([1.0 if labels.is_left(m) else -1.0 for m in labels.MOSAS])
    return np.repeat(sign[:, None] * math.pi / 6, int(round(duration * FS)), axis=1)


def band_power(x: np.ndarray, f_model: np.ndarray | None = None):
    """Welch PSD (averaged over the leading axes) per decade of :data:`DECADES`."""
    f, p = signal.welch(x, fs=FS, nperseg=NPERSEG, detrend="linear")
    p = p.reshape(-1, f.size).mean(axis=0)
    return f, p, [(f >= a) & (f < b) for a, b in DECADES]


# ----------------------------------------------------------------------------- defaults change nothing

def test_defaults_are_the_white_linear_readout_bit_for_bit(monkeypatch):
    """With every option at its schema default no array is touched: the 1/f synthesis is never
    called, the kernel gets no response, and the measured (redundant) angles are the true ones
    plus the white streams ("closedloop", "dws"[_redundant], mosa, angle), bit for bit."""
    model = ro.dws_readout(CFG, FS)
    assert model.ideal and not model.coloured and model.attributes() == {}
    x, y = np.ones(3), np.zeros(3)
    assert model.respond(0, x, y)[0] is x and model.respond(0, x, y)[1] is y
    assert model.sensing(1, 3, FS, x, "dws", "12", "eta") is x
    assert model.satellite(0, 1, np.zeros((6, 3))) is None

    def forbidden(*args, **kwargs):
        raise AssertionError("the 1/f synthesis ran with the default config")

    seen = []

    def kernel(*args, **kwargs):
        seen.append(args[7] if len(args) > 7 else kwargs.get("readout"))
        return real(*args, **kwargs)

    real = clsim.simulate_satellite
    monkeypatch.setattr(ro, "generate_shape", forbidden)
    monkeypatch.setattr(clsim, "simulate_satellite", kernel)
    duration, seed = 300.0, 9
    ds = cl.simulate_jitter(fixed_psi(duration), FS, duration, "single", True, CFG, seed)
    assert seen == [None, None, None]
    n_tr = int(round(CFG["transient"] * FS))
    std = CFG["dws"]["asd"] / CFG["dws"]["magnification"] * math.sqrt(FS / 2)
    for kind, suffix in (("dws", "measured"), ("dws_redundant", "redundant")):
        for angle in ("eta", "phi"):
            for i, m in enumerate(labels.MOSAS):
                white = (stream_rng(seed, "closedloop", kind, m, angle).standard_normal(n_tr + ds.sizes["time"])
                         * std)[n_tr:]
                want = ds[f"dws_{angle}"].values[i] + white
                assert np.array_equal(ds[f"dws_{angle}_{suffix}"].values[i], want), (kind, angle, m)
    assert not any(k.startswith(("dws_gain", "dws_cross", "dws_cubic", "dws_sensing_flicker")) for k in ds.attrs)
    # the options written out at their default values, per MOSA: the same bits
    zeros = {m: 0.0 for m in labels.MOSAS}
    spelled = section({"corner": 0.0, "gain_error": zeros, "cross_talk": zeros, "cubic": zeros})
    monkeypatch.setattr(clsim, "simulate_satellite", real)
    again = cl.simulate_jitter(fixed_psi(duration), FS, duration, "single", True, spelled, seed)
    for var in ds.data_vars:
        assert np.array_equal(ds[var].values, again[var].values), var


def test_non_ideal_kernel_branch_reduces_to_the_ideal_one():
    """The response branch of the loop kernel with an identity response (a cubic that underflows
    to zero) gives the white-readout loop to rounding, modulation on (it is compared with the
    nominal set-point reading inside that branch)."""
    duration = 300.0
    psi = fixed_psi(duration)
    a = cl.simulate_jitter(psi, FS, duration, "symmetric", True, CFG, 3)
    b = cl.simulate_jitter(psi, FS, duration, "symmetric", True, section({"cubic": 1e-300}), 3)
    assert "dws_cubic" in b.attrs
    for var in ("sc_roll", "sc_yaw", "mosa_yaw", "dws_eta", "dws_phi", "dws_eta_measured", "dws_phi_measured"):
        scale = np.abs(a[var].values).max()
        np.testing.assert_allclose(b[var].values, a[var].values, rtol=0, atol=1e-13 * scale, err_msg=var)


# ----------------------------------------------------------------------------- 1/f sensing noise

@pytest.fixture(scope="module")
def flicker_run():
    """1 h, sensing noise alone (thruster and MOSA torque off), corner 0.1 Hz, ψ = ±30°."""
    def off():
        return {"enabled": False}

    cfg = section({"corner": 0.1}, thruster=off(), mosa_torque=off())
    white = section(thruster=off(), mosa_torque=off())
    return cfg, white, cl.simulate_jitter(fixed_psi(3600.0), FS, 3600.0, "single", False, cfg, 4)


def _decade_ratios(p: np.ndarray, model_psd: np.ndarray, bands) -> np.ndarray:
    """sqrt of the mean of PSD/model over the Welch bins of each band (every bin weighs alike,
    so a steep spectrum is not judged by its lowest bins alone)."""
    return np.array([math.sqrt(np.mean(p[s] / model_psd[s])) for s in bands])


def test_flicker_sensing_noise_has_its_model_asd(flicker_run):
    """measured − true of both readouts (24 series) is the sensing noise: its ASD averaged per
    decade matches asd/M·sqrt(1 + corner/f) within 15% from 1 mHz to 1 Hz (measured: 0.3%);
    the white model and a (corner/f)² model miss by far more."""
    cfg, white, ds = flicker_run
    noise = np.stack([(ds[f"dws_{a}_{k}"] - ds[f"dws_{a}"]).values for a in ("eta", "phi")
                      for k in ("measured", "redundant")])
    f, p, bands = band_power(noise)
    model = ro.sensing_asd(f, cfg) ** 2
    ratios = _decade_ratios(p, model, bands)
    print("noise / model per decade", np.round(ratios, 4))
    assert np.all(np.abs(ratios - 1) < 0.15), ratios
    wrong_white = _decade_ratios(p, ro.sensing_asd(f, white) ** 2, bands)
    with np.errstate(divide="ignore"):
        wrong_red = _decade_ratios(p, ro.sensing_asd(f, white) ** 2 * (1 + (0.1 / f) ** 2), bands)
    for wrong in (wrong_white, wrong_red):
        assert np.max(np.abs(wrong - 1)) > 0.5, wrong
    assert ds.attrs["dws_sensing_flicker_level"] == pytest.approx(1e-8 / 300 * math.sqrt(0.1))


def test_flicker_noise_reaches_the_true_angles_through_the_loop(flicker_run):
    """The loop feeds the sensing noise into the true angles: with the 1/f part their ASD follows
    the closed-loop transfer times the coloured input (within 15% per decade) and rises above
    the white-noise prediction where the 1/f part dominates (factor ≥ 1.5 below 0.1 Hz)."""
    cfg, white, ds = flicker_run
    for var, side in (("dws_eta", "left"), ("dws_phi", "left"), ("dws_phi", "right")):
        # the three satellites share one transfer per side (ψ = ±30°): average their spectra
        mosas = [labels.left_mosa(sc) if side == "left" else labels.right_mosa(sc) for sc in labels.SPACECRAFT]
        f, p, bands = band_power(ds[var].sel(mosa=mosas).values)
        keep = f > 0
        pred = cl.predicted_asd(f[keep], "single", cfg, FS, sources=("dws",))[f"{var}_{side}"] ** 2
        pred_white = cl.predicted_asd(f[keep], "single", white, FS, sources=("dws",))[f"{var}_{side}"] ** 2
        bands = [s[keep] for s in bands]
        ratios = _decade_ratios(p[keep], pred, bands)
        rise = _decade_ratios(p[keep], pred_white, bands)
        print(var, side, "sim / coloured model", np.round(ratios, 3), "sim / white model", np.round(rise, 3))
        assert np.all(np.abs(ratios - 1) < 0.15), (var, side, ratios)
        assert np.all(rise[:2] > 1.5), (var, side, rise)


# ----------------------------------------------------------------------------- gain error, cross-talk in the loop

def test_gain_error_and_cross_talk_change_the_loop_as_the_linear_model_says():
    """Per-MOSA gain errors (±0.3) and cross-talk (±0.2) in the primary readout: the simulated
    angles follow the closed loop with that readout response (within 12% per decade 0.01–1 Hz,
    every satellite), not the ideal loop (off by more than 15% somewhere): the kernel's response
    branch and the LTI model are two independent implementations."""
    gains = {m: 0.3 * (-1) ** k for k, m in enumerate(labels.MOSAS)}
    cross = {m: 0.2 * (-1) ** (k // 2) for k, m in enumerate(labels.MOSAS)}
    cfg = section({"gain_error": gains, "cross_talk": cross})
    model = ro.dws_readout(cfg, FS)
    ds = cl.simulate_jitter(fixed_psi(3600.0), FS, 3600.0, "single", False, cfg, 4)
    worst_ideal = 0.0
    for sc in labels.SPACECRAFT:
        left, right = labels.left_mosa(sc), labels.right_mosa(sc)
        resp = ro.response_matrix(model, labels.MOSAS.index(left), labels.MOSAS.index(right))
        for name, series in (("dws_eta_left", ds.dws_eta.sel(mosa=left)), ("dws_phi_left", ds.dws_phi.sel(mosa=left)),
                             ("sc_pitch", ds.sc_pitch.sel(sc=sc)), ("sc_yaw", ds.sc_yaw.sel(sc=sc)),
                             ("dws_phi_measured_right", ds.dws_phi_measured.sel(mosa=right))):
            f, p, bands = band_power(series.values)
            keep = f > 0
            bands = [s[keep] for s in bands[1:]]
            pred = cl.predicted_asd(f[keep], "single", cfg, FS, response=resp)[name] ** 2
            ideal = cl.predicted_asd(f[keep], "single", CFG, FS)[name] ** 2
            ratios = _decade_ratios(p[keep], pred, bands)
            worst_ideal = max(worst_ideal, np.max(np.abs(_decade_ratios(p[keep], ideal, bands) - 1)))
            assert np.all(np.abs(ratios - 1) < 0.12), (sc, name, ratios)
    print("largest miss of the ideal-loop model", round(worst_ideal, 3))
    assert worst_ideal > 0.15
    assert np.array_equal(ds.attrs["dws_gain_error"], [gains[m] for m in labels.MOSAS])


def test_a_readout_that_breaks_the_loop_is_refused_naming_its_key():
    """A negative cubic folds the DWS response over at large angles and the loop runs away;
    a cross-talk as large as 1 + gain error leaves no pitch/yaw distinction (refused at build)."""
    with pytest.raises(ValueError, match=r"closed_loop\.dws\.cubic"):
        cl.simulate_jitter(fixed_psi(600.0), FS, 600.0, "single", False, section({"cubic": -1e17}), 1)
    bad = validate_config({"closed_loop": {"dws": {"gain_error": {**GAINS, "31": -0.5}, "cross_talk": 0.5}}})
    with pytest.raises(ConfigError, match=r"closed_loop\.dws\.cross_talk: MOSA 31"):
        check_config(bad)
    with pytest.raises(ConfigError, match=r"closed_loop\.dws\.corner"):
        check_config(validate_config({"closed_loop": {"dws": {"enabled": False, "corner": 0.1}}}))
    with pytest.raises(ConfigError, match=r"closed_loop\.dws\.gain_error"):
        validate_config({"closed_loop": {"dws": {"gain_error": 0.7}}})
    with pytest.raises(ConfigError, match=r"closed_loop\.dws\.cubic: .* is a required property"):
        validate_config({"closed_loop": {"dws": {"cubic": {m: 1.0 for m in labels.MOSAS[:-1]}}}})


# ----------------------------------------------------------------------------- the estimate and the residual

CHAIN_DURATION = 1200.0


@pytest.fixture(scope="module")
def chain():
    """TTL as the only signal in the data (instrument noise off), the loop without sensing noise,
    C3_14 in the hf band; ``estimate(eta, phi)`` fits with the given primary readout."""
    from tqpipe.physics.instrument import simulate_measurements
    from tqpipe.physics.orbits import simulate_orbits, tdi_delays
    from tqpipe.study.channel import ChannelInputs, estimate_variant
    from tqpipe.tdi import TdiSettings, load_catalogue, run_tdi

    cfg = validate_config({"duration": CHAIN_DURATION})
    seed = cfg["seed"]
    orb = simulate_orbits(CHAIN_DURATION, FS, cfg["orbit"], seed)
    quiet = section({"enabled": False})
    jit = cl.simulate_jitter(orb["psi"], FS, CHAIN_DURATION, "single", False, quiet, seed)
    meas = simulate_measurements(orb, jit, {s: {"enabled": False} for s in cfg["noise"] if s != "f_min"},
                                 cfg["ttl"], cfg["instrument"], seed)
    td = run_tdi(meas, tdi_delays(orb, meas["time"].values, False), FS,
                 ["X", "Y", "Z", "C3_14_r1", "C3_14_r2", "C3_14_r3"],
                 TdiSettings(order=cfg["tdi"]["order"], clock_correction="off"))
    catalogue = load_catalogue()
    true = (jit["dws_eta"].values, jit["dws_phi"].values)
    # white sensing noise at the configured level, as the loop would add it (its own streams)
    std = CFG["dws"]["asd"] / CFG["dws"]["magnification"] * math.sqrt(FS / 2)
    noise = tuple(std * stream_rng(seed, "test_dws_readout", a).standard_normal(true[0].shape) for a in ("eta", "phi"))

    cache = {}

    def estimate(eta: np.ndarray, phi: np.ndarray):
        if eta is true[0] and phi is true[1] and "ideal" in cache:  # the noise-free ideal fit, shared
            return cache["ideal"]
        j = jit.copy()
        j["dws_eta_measured"] = (("mosa", "time"), eta)
        j["dws_phi_measured"] = (("mosa", "time"), phi)
        ds = estimate_variant(ChannelInputs(orb, j, meas, td), catalogue, "C3_14", "hf", cfg["estimation"],
                              cfg["tdi"])
        if eta is true[0] and phi is true[1]:
            cache["ideal"] = ds
        return ds

    return true, noise, estimate


def respond(over: dict, eta: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The primary readout's noise-free response with the options ``over``."""
    model = ro.dws_readout(section(over), FS)
    out = [model.respond(i, eta[i], phi[i]) for i in range(len(labels.MOSAS))]
    return np.stack([o[0] for o in out]), np.stack([o[1] for o in out])


def unmix(ds, gains: dict, cross: dict) -> np.ndarray:
    """R⁻¹ applied to each (η, φ) pair of coefficients of the same MOSA, direction and term:
    TTL = Cᵀ a = (R⁻¹C)ᵀ (R a), so a fit to the readout R a returns R⁻¹ C."""
    names = [str(p) for p in ds["param"].values]
    est = ds["estimate"].values
    out = np.empty_like(est)
    for k, name in enumerate(names):
        mosa, direction, angle, term = name.split("_")
        if angle != "eta":
            continue
        j = names.index(f"{mosa}_{direction}_phi_{term}")
        r = np.array([[1 + gains[mosa], cross[mosa]], [cross[mosa], 1 + gains[mosa]]])
        out[k], out[j] = np.linalg.solve(r, [est[k], est[j]])
    return out


def test_gain_error_and_cross_talk_are_absorbed_by_the_coefficients(chain):
    """TTL is linear in the angles, so a linear readout error of the readout that is used to
    estimate and to subtract moves the coefficients (to R⁻¹ C: 1/(1+g) and the pitch–yaw mix)
    and nothing else. Noise-free readout, per-MOSA gain errors and cross-talk of a few %: the
    coefficients move by exactly that (to 1e-6 of the largest; 5% of their rms here), the
    residual stays at the fit's numerical floor (~1e-6 of the requirement)."""
    true, _, estimate = chain
    ideal = estimate(*true)
    skewed = estimate(*respond({"gain_error": GAINS, "cross_talk": CROSS}, *true))
    truth = ideal["truth"].values
    moved = np.sqrt(np.mean((skewed["estimate"].values - ideal["estimate"].values) ** 2) / np.mean(truth**2))
    print(f"noise-free: coefficients moved {moved:.4f} of their rms; residual/requirement "
          f"{ideal.attrs['max_residual_ratio']:.3g} -> {skewed.attrs['max_residual_ratio']:.3g}")
    np.testing.assert_allclose(skewed["estimate"].values, unmix(ideal, GAINS, CROSS), rtol=0,
                               atol=1e-6 * np.abs(truth).max())
    assert moved > 0.02
    assert max(ideal.attrs["max_residual_ratio"], skewed.attrs["max_residual_ratio"]) < 1e-4


def test_with_sensing_noise_the_residual_stays_and_the_fit_is_the_unmixed_one(chain):
    """With the configured white sensing noise n on the readout: the residual of the fit to
    R a + n stays within 5% of the fit to a + n (measured ×0.998: gain errors of a few % of both
    signs change only the regressors' noise-to-signal), and it is exactly the fit to a + R⁻¹n
    mapped by R⁻¹ (the same subtraction, to rounding)."""
    true, noise, estimate = chain
    r_eta, r_phi = respond({"gain_error": GAINS, "cross_talk": CROSS}, *true)
    noisy_ideal = estimate(true[0] + noise[0], true[1] + noise[1])
    noisy = estimate(r_eta + noise[0], r_phi + noise[1])
    change = noisy.attrs["max_residual_ratio"] / noisy_ideal.attrs["max_residual_ratio"]
    print(f"with sensing noise: residual/requirement {noisy_ideal.attrs['max_residual_ratio']:.4g} -> "
          f"{noisy.attrs['max_residual_ratio']:.4g} (x{change:.4f})")
    assert abs(change - 1) < 0.05
    unmixed = [np.empty_like(noise[0]), np.empty_like(noise[1])]
    for i, m in enumerate(labels.MOSAS):  # R a + n = R (a + R⁻¹ n)
        r = np.array([[1 + GAINS[m], CROSS[m]], [CROSS[m], 1 + GAINS[m]]])
        unmixed[0][i], unmixed[1][i] = np.linalg.solve(r, np.stack([noise[0][i], noise[1][i]]))
    equivalent = estimate(true[0] + unmixed[0], true[1] + unmixed[1])
    scale = np.abs(noisy["truth"].values).max()
    np.testing.assert_allclose(noisy["estimate"].values, unmix(equivalent, GAINS, CROSS), rtol=1e-7, atol=1e-9 * scale)
    np.testing.assert_allclose(noisy["residual_asd"].values, equivalent["residual_asd"].values, rtol=1e-6)


CUBIC = 1.0e15  # rad^-2: k⟨θ²⟩ ≈ 1e-3 at the ~1 nrad rms of the default loop's true angles


def test_cubic_term_is_not_absorbed_it_biases_the_fit_and_raises_the_residual(chain):
    """A cubic response k θ³ is not linear in the angles: at k = 1e15 rad^-2 (k⟨θ²⟩ ≈ 1e-3) and a
    noise-free readout the constants come out shrunk by ≈ 3k⟨θ²⟩ (the cubic's linear part
    ⟨θ·θ³⟩/⟨θ²⟩ = 3⟨θ²⟩ for Gaussian angles; measured ×0.9973 against 1 − 3k⟨θ²⟩ = 0.9972) and
    the residual rises from the fit's numerical floor (6e-7 of the requirement) to 0.69 of it
    (20 min; 0.155 over 6 h, docs/physics.md)."""
    true, _, estimate = chain
    ideal = estimate(*true)
    cubic = estimate(*respond({"cubic": CUBIC}, *true))
    const = np.array([str(p).endswith("constant") for p in ideal["param"].values])
    truth = ideal["truth"].values
    shrink = float(np.median(cubic["estimate"].values[const] / truth[const]))
    mean_square = float(np.mean(np.concatenate([true[0], true[1]]) ** 2))
    lo, hi = ideal.attrs["max_residual_ratio"], cubic.attrs["max_residual_ratio"]
    print(f"cubic {CUBIC:g}: k<θ²> = {CUBIC * mean_square:.3g}, constants x{shrink:.5f} (1 - 3k<θ²> = "
          f"{1 - 3 * CUBIC * mean_square:.5f}), residual/requirement {lo:.3g} -> {hi:.3g}")
    assert 1 - 6 * CUBIC * mean_square < shrink < 1 - 1.5 * CUBIC * mean_square
    assert hi > 0.05 and hi > 1e4 * lo
    assert np.all(cubic["residual_asd"].values >= ideal["residual_asd"].values)


def test_noise_only_realisation_keeps_the_noise_model_not_the_response():
    """The noise-only loop (the corrected estimator's model of the sensing noise) keeps the
    configured spectrum, 1/f part included, and runs the nominal readout response: a known
    gain error or cross-talk would have been calibrated out."""
    psi, duration = fixed_psi(300.0), 300.0
    both = section({"corner": 0.1, "gain_error": 0.05, "cross_talk": 0.02, "cubic": 1e15})
    got = cl.noise_only_jitter(psi, FS, duration, "single", both, 7)
    want = cl.noise_only_jitter(psi, FS, duration, "single", section({"corner": 0.1}), 7)
    assert "dws_gain_error" not in got.attrs and "dws_sensing_flicker_level" in got.attrs
    for var in want.data_vars:
        assert np.array_equal(got[var].values, want[var].values), var
