"""Estimators beyond plain LS: errors-in-variables corrections and the joint fit over rotations.

Synthetic truth throughout; the statistical checks compare the mean over seeds with the seed
scatter (σ of the mean = scatter / √N_seeds) and never use timing.
"""

import numpy as np
import pytest
from scipy import signal, stats

from tqpipe import estimation
from tqpipe.rng import stream_rng

FS = 5.0
BAND = (0.1, 1.0)
N = 20000
EDGE = 100.0  # s
CUT = int(round(EDGE * FS))


def _prefilter(x: np.ndarray) -> np.ndarray:
    """Band-pass and edge-cut, as the caller of linear_estimate does once per series."""
    return estimation.bandpass(x, FS, BAND)[..., CUT: x.shape[-1] - CUT]


def _regressors(rng, p, n):
    """Correlated, coloured regressors like closed-loop angles through a channel."""
    white = rng.standard_normal((p, n))
    mix = np.eye(p) + 0.6 * rng.standard_normal((p, p)) / np.sqrt(p)
    base = mix @ white
    return np.cumsum(base, axis=1) * 1e-9 + base * 3e-10  # red + white, rad-like scale


# ----------------------------------------------------------------------------- errors in variables

EIV_P = 5
EIV_SEEDS = 24
EIV_NOISE_TO_SIGNAL = 0.3  # in-band variance ratio of regressor noise to true regressor


@pytest.fixture(scope="module")
def eiv_run():
    """Fixed true design; per seed: sensing noise E, an independent E' for G, redundant readout."""
    a_true = _regressors(stream_rng(10, "eiv", "design"), EIV_P, N)
    a_true_f = _prefilter(a_true)
    theta = np.array([2.0, -1.5, 1.0, 2.5, -2.0]) * 1e-3
    mix = np.eye(EIV_P) + 0.4 * stream_rng(10, "eiv", "mix").standard_normal((EIV_P, EIV_P)) / np.sqrt(EIV_P)

    def unit_sensing(rng):
        # known process: correlated across regressors, red (AR(1)) in time
        return signal.lfilter([1.0], [1.0, -0.7], mix @ rng.standard_normal((EIV_P, N)), axis=1)

    # per-regressor amplitude for the target in-band noise-to-signal ratio (from the known process)
    calib = _prefilter(np.concatenate([unit_sensing(stream_rng(0, "eiv", "calib", k)) for k in range(4)], axis=1))
    amp = np.sqrt(EIV_NOISE_TO_SIGNAL * np.var(a_true_f, axis=1) / np.var(calib, axis=1))

    def sensing(seed, name):
        return amp[:, None] * unit_sensing(stream_rng(seed, "eiv", name))

    data_noise = 0.05 * np.std(a_true_f.T @ theta)
    out = {m: [] for m in estimation.METHODS}
    sigmas = {m: [] for m in estimation.METHODS}
    ratios = []
    for seed in range(EIV_SEEDS):
        e = sensing(seed, "sensing")
        ratios.append(np.var(_prefilter(e), axis=1) / np.var(a_true_f, axis=1))
        a = _prefilter(a_true + e)
        y = _prefilter(a_true.T @ theta + data_noise * stream_rng(seed, "eiv", "data").standard_normal(N))
        # what the pipeline can do: G from an independent simulated realisation, propagated alike
        e_gram = _prefilter(sensing(seed, "gram"))
        gram = e_gram @ e_gram.T
        z = _prefilter(a_true + sensing(seed, "redundant"))  # redundant DWS readout
        for method in estimation.METHODS:
            le = estimation.linear_estimate(y, a, method, noise_gram=gram, instruments=z)
            out[method].append(le.estimate)
            sigmas[method].append(le.sigma())
    print(f"\nEIV: in-band noise/signal variance {np.mean(ratios):.3f}")
    for m in estimation.METHODS:  # reported only: the sandwich ignores the randomness of M itself
        print(f"EIV {m}: σ / scatter = {np.round(np.mean(sigmas[m], 0) / np.std(out[m], 0, ddof=1), 2)}")
    return theta, {m: np.array(v) for m, v in out.items()}


def _shrinkage_z(theta, estimates):
    """Projection of the estimate on the truth, θᵀθ̂/θᵀθ: mean, and its deviation from 1 in σ."""
    s = estimates @ theta / (theta @ theta)
    return s.mean(), (s.mean() - 1.0) / (s.std(ddof=1) / np.sqrt(s.size))


def test_plain_ls_is_biased_toward_zero_by_regressor_noise(eiv_run):
    theta, out = eiv_run
    shrink, z = _shrinkage_z(theta, out["ls"])
    print(f"LS: shrinkage {shrink:.4f}, bias {z:.1f} σ")
    assert z <= -5.0, z
    assert shrink < 0.9  # ≈ 1 / (1 + 0.3) attenuation, mixed by the regressor correlations


@pytest.mark.parametrize("method", ["corrected", "iv"])
def test_corrected_ls_and_iv_are_unbiased(eiv_run, method):
    theta, out = eiv_run
    est = out[method]
    sigma_mean = est.std(axis=0, ddof=1) / np.sqrt(EIV_SEEDS)
    z = (est.mean(axis=0) - theta) / sigma_mean
    shrink, z_shrink = _shrinkage_z(theta, est)
    print(f"{method}: per-parameter bias {np.round(z, 2)} σ, shrinkage {shrink:.4f} ({z_shrink:.2f} σ)")
    # along the truth (the direction the LS bias acts in): within 2σ
    assert abs(z_shrink) < 2.0, z_shrink
    # per parameter: a 2σ cut on 5 parameters would fail by chance ~1 time in 4; use the
    # Bonferroni-corrected two-sided 5 % Student-t bound instead (≈2.8σ here)
    bound = stats.t.ppf(1 - 0.05 / (2 * EIV_P), EIV_SEEDS - 1)
    assert np.all(np.abs(z) < bound), (z, bound)


def test_corrected_ls_with_loop_feedback_needs_the_cross_product_gram():
    """A control loop feeds the sensing noise into the true angles (A_true = S + L E): the bias
    is E[A^T E] = E[E^T E] + E[(L E)^T E], non-symmetric. G from an independent noise-only
    simulation of the loop removes it; E'^T E' alone does not."""
    p, seeds = 3, 20
    s_true = _regressors(stream_rng(20, "loop", "design"), p, N)
    theta = np.array([2.0, -1.0, 1.5]) * 1e-3
    amp = 0.5 * np.std(_prefilter(s_true), axis=1, keepdims=True) / np.sqrt(FS / 2)
    coupling = np.array([[1.0, 0.6, 0.0], [0.0, 1.0, 0.6], [0.6, 0.0, 1.0]])  # one angle's noise moves another

    def noise(seed, name):
        e = amp * stream_rng(seed, "loop", name).standard_normal((p, N))
        # loop response: the actuator follows the noisy reading one sample later
        return e, -0.8 * coupling @ signal.lfilter([0.0, 1.0], [1.0], e, axis=1)

    full, noise_only = [], []
    for seed in range(seeds):
        e, le = noise(seed, "sensing")
        a_true = s_true + le
        y = _prefilter(a_true.T @ theta)
        a = _prefilter(a_true + e)
        e2, le2 = noise(seed, "gram")  # noise-only simulation of the loop, independent realisation
        g_full = _prefilter(le2 + e2) @ _prefilter(e2).T
        g_noise = _prefilter(e2) @ _prefilter(e2).T
        assert not np.allclose(g_full, g_full.T, rtol=0.05, atol=0)
        full.append(estimation.linear_estimate(y, a, "corrected", noise_gram=g_full).estimate)
        noise_only.append(estimation.linear_estimate(y, a, "corrected", noise_gram=g_noise).estimate)
    for name, est, ok in (("E[A^T E]", np.array(full), True), ("E[E^T E]", np.array(noise_only), False)):
        shrink, z = _shrinkage_z(theta, est)
        print(f"loop, corrected with {name}: shrinkage {shrink:.4f} ({z:.1f} σ)")
        assert (abs(z) < 2.0) == ok, (name, z)


# ----------------------------------------------------------------------------- joint rotations

JOINT_P = 4
JOINT_SEEDS = 40
#: the shared noise enters each rotation through a different filter: identity, 1-sample delay, FIR
JOINT_FILTERS = (np.array([1.0]), np.array([0.0, 1.0]), np.array([0.6, 0.3, 0.1]))
JOINT_PAD = 8  # filter start-up samples dropped


@pytest.fixture(scope="module")
def joint_run():
    base = _regressors(stream_rng(20, "joint", "design"), JOINT_P, N + JOINT_PAD)
    mix_rng = stream_rng(20, "joint", "mix")
    mixes = [np.eye(JOINT_P) + 0.3 * mix_rng.standard_normal((JOINT_P, JOINT_P)) / np.sqrt(JOINT_P)
             for _ in JOINT_FILTERS]
    raw = [(m @ base)[:, JOINT_PAD:] for m in mixes]
    regs = [_prefilter(r) for r in raw]
    theta = np.array([2.0, -1.0, 1.5, -2.5]) * 1e-3
    res = {k: ([], []) for k in ("joint", "ivw")}
    corr = None
    for seed in range(JOINT_SEEDS):
        noise = 1e-12 * stream_rng(seed, "joint", "noise").standard_normal(N + JOINT_PAD)
        fits = []
        for r, b in enumerate(JOINT_FILTERS):
            y = raw[r].T @ theta + signal.lfilter(b, [1.0], noise)[JOINT_PAD:]  # same n in every rotation
            fits.append(estimation.linear_estimate(_prefilter(y), regs[r]))
        theta_j, cov_j, stacked = estimation.combine_joint(fits)
        theta_i, cov_i = estimation.combine_ivw_estimates(fits)
        for key, (t, c) in (("joint", (theta_j, cov_j)), ("ivw", (theta_i, cov_i))):
            res[key][0].append(t)
            res[key][1].append(np.sqrt(np.diag(c)))
        if corr is None:
            d = np.sqrt(np.diag(stacked))
            corr = stacked / np.outer(d, d)
    p = JOINT_P
    rho = [np.diag(corr[r * p:(r + 1) * p, s * p:(s + 1) * p]) for r, s in ((0, 1), (0, 2), (1, 2))]
    print(f"\nrotation correlations per parameter (seed 0): {np.round(rho, 2).tolist()}")
    ratios = {}
    for key, (ests, sigmas) in res.items():
        ests = np.array(ests)
        ratios[key] = np.mean(sigmas, axis=0) / ests.std(axis=0, ddof=1)
        print(f"{key}: σ / scatter = {np.round(ratios[key], 3)}")
    return ratios, np.min(rho)


def test_joint_sigma_matches_scatter(joint_run):
    ratios, rho_min = joint_run
    assert rho_min > 0.75  # the setup is what it claims: strongly correlated rotations
    assert np.all((ratios["joint"] > 1 / 1.5) & (ratios["joint"] < 1.5)), ratios["joint"]


def test_naive_ivw_sigma_is_too_small_for_shared_noise(joint_run):
    ratios, _ = joint_run
    # fully shared noise would give 1/√3 ≈ 0.58
    assert np.all(ratios["ivw"] < 0.85), ratios["ivw"]


def _rotation(seed, p=3, n=6000, noise=None):
    rng = stream_rng(seed, "rotation")
    a = _prefilter(_regressors(rng, p, n))
    noise = rng.standard_normal(n) * 1e-12 if noise is None else noise
    y = a.T @ np.linspace(1e-3, 2e-3, p) + _prefilter(noise)
    return y, a


def test_identical_rotations_carry_no_extra_information():
    """Three copies of one rotation: C is exactly rank p, the joint fit must return the single fit."""
    y, a = _rotation(5)
    single = estimation.linear_estimate(y, a)
    theta, cov, stacked = estimation.combine_joint([single] * 3)
    assert stacked.shape == (9, 9)
    np.testing.assert_allclose(theta, single.estimate, rtol=1e-8)
    np.testing.assert_allclose(cov, single.covariance(), rtol=1e-6)
    _, cov_ivw = estimation.combine_ivw_estimates([single] * 3)
    np.testing.assert_allclose(cov_ivw, single.covariance() / 3, rtol=1e-8)  # the naive answer


def test_stacked_diagonal_blocks_are_the_individual_sandwiches():
    noise = stream_rng(6, "shared").standard_normal(6000) * 1e-12
    fits = [estimation.linear_estimate(*_rotation(s, noise=np.roll(noise, s))) for s in (7, 8)]
    c = estimation.stacked_covariance(fits)
    np.testing.assert_allclose(c[:3, :3], fits[0].covariance(), rtol=1e-12)
    np.testing.assert_allclose(c[3:, 3:], fits[1].covariance(), rtol=1e-12)
    np.testing.assert_array_equal(c, c.T)
    assert np.linalg.eigvalsh(c / np.outer(np.sqrt(np.diag(c)), np.sqrt(np.diag(c))))[0] > -1e-12


def test_each_sandwich_is_computed_once_for_the_covariance_and_the_joint_fit(monkeypatch):
    """The joint fit's diagonal blocks are the covariances' own sandwiches (the same bits, not a
    second product), and a caller changing a returned covariance changes no later one."""
    import importlib

    fit, combine = (importlib.import_module(f"tqpipe.estimation.{m}") for m in ("fit", "combine"))
    calls = []
    original = fit._spectral_meat

    def counted(*args):
        calls.append(1)
        return original(*args)

    monkeypatch.setattr(fit, "_spectral_meat", counted)
    monkeypatch.setattr(combine, "_spectral_meat", counted)
    noise = stream_rng(6, "shared").standard_normal(6000) * 1e-12
    fits = [estimation.linear_estimate(*_rotation(s, noise=np.roll(noise, s))) for s in (7, 8)]
    covs = [f.covariance() for f in fits]
    assert len(calls) == 2
    stacked = estimation.stacked_covariance(fits)
    assert len(calls) == 3  # the off-diagonal block only
    fresh = [estimation.linear_estimate(*_rotation(s, noise=np.roll(noise, s))) for s in (7, 8)]
    np.testing.assert_array_equal(stacked, estimation.stacked_covariance(fresh))
    covs[0][:] = 0.0
    np.testing.assert_array_equal(fits[0].covariance(), fresh[0].covariance())


@pytest.mark.parametrize("n", [256, 255])
def test_frequency_domain_sandwich_equals_explicit_circulant_covariance(n):
    """Unsmoothed periodograms ⇔ circulant Σ_rs[t, u] = c_rs(t − u), c_rs(τ) = (1/n) Σ_t r_r(t+τ) r_s(t).

    Catches sign/conjugation errors of the cross-spectrum (delays) and the two-sided weights
    (DC and, for even n, Nyquist), which the statistical tests are only weakly sensitive to.
    """
    rng = stream_rng(70, "circulant", n)
    a1, a2, z2 = rng.standard_normal((3, 2, n))
    y1, y2 = rng.standard_normal((2, n))
    fits = [estimation.linear_estimate(y1, a1), estimation.linear_estimate(y2, a2, "iv", instruments=a2 + z2)]
    c = estimation.stacked_covariance(fits, smooth_bins=1)
    bases = [a1, a2 + z2]
    lag = (np.arange(n)[:, None] - np.arange(n)[None, :]) % n
    for r in range(2):
        for s in range(2):
            rr, rs = fits[r].residual, fits[s].residual
            c_lag = np.array([np.dot(np.roll(rr, -tau), rs) for tau in range(n)]) / n
            expected = fits[r].bread @ bases[r] @ c_lag[lag] @ bases[s].T @ fits[s].bread.T
            np.testing.assert_allclose(c[2 * r:2 * r + 2, 2 * s:2 * s + 2], expected, rtol=1e-9, atol=0)
    np.testing.assert_allclose(fits[0].covariance(smooth_bins=1), c[:2, :2], rtol=1e-12)


# ----------------------------------------------------------------------------- consistency with fit

def test_ls_covariance_equals_fit_sandwich():
    rng = stream_rng(30, "test", "fit-vs-linear")
    p = 6
    a_raw = _regressors(rng, p, N)
    y_raw = a_raw.T @ rng.uniform(-3e-3, 3e-3, p) + rng.standard_normal(N) * 1e-13
    y_f, a_f = estimation.bandpass(y_raw, FS, BAND), estimation.bandpass(a_raw, FS, BAND)
    ref = estimation.fit(y_f, a_f, FS, BAND, edge=EDGE, prefiltered=True)
    y, a = estimation.edge_cut(y_f, a_f, FS, BAND, edge=EDGE)
    # the window after the edge cut, shortened to a fast FFT length (13-smooth)
    assert 0.997 * (y_f.size - 2 * CUT) <= y.size <= y_f.size - 2 * CUT
    le = estimation.linear_estimate(y, a, "ls")
    np.testing.assert_allclose(le.estimate, ref.estimate, rtol=1e-10)
    np.testing.assert_allclose(le.covariance(), ref.covariance, rtol=1e-8)
    np.testing.assert_allclose(le.sigma(), ref.sigma, rtol=1e-8)
    assert le.condition_number == pytest.approx(ref.condition_number, rel=1e-12)
    assert le.n_samples == ref.n_samples and le.method == "ls"
    np.testing.assert_allclose(le.residual, y - a.T @ le.estimate)


def test_estimators_agree_without_regressor_noise():
    """Exact regressors: zero noise Gram and instruments = regressors reduce both to LS."""
    y, a = _rotation(40)
    ls = estimation.linear_estimate(y, a)
    corrected = estimation.linear_estimate(y, a, "corrected", noise_gram=np.zeros((3, 3)))
    iv = estimation.linear_estimate(y, a, "iv", instruments=a)
    for other in (corrected, iv):
        np.testing.assert_allclose(other.estimate, ls.estimate, rtol=1e-9)
        np.testing.assert_allclose(other.covariance(), ls.covariance(), rtol=1e-7)


# ----------------------------------------------------------------------------- bad input

def _bad_cases():
    y, a = _rotation(50)
    nan_y, nan_a = y.copy(), a.copy()
    nan_y[10] = np.nan
    nan_a[1, 20] = np.nan
    nan_z = a.copy()
    nan_z[2, 5] = np.inf
    return [
        ("y 2-D", dict(y=y[None], a=a), r"y must be \(n,\)"),
        ("length mismatch", dict(y=y[:-1], a=a), r"y must be \(n,\) and a \(p, n\)"),
        ("NaN in y", dict(y=nan_y, a=a), r"y contains NaN"),
        ("NaN in a", dict(y=y, a=nan_a), r"a contains NaN.*\(1, 20\)"),
        ("unknown method", dict(y=y, a=a, method="tls"), r"method must be one of"),
        ("iv without instruments", dict(y=y, a=a, method="iv"), r"instruments .* required"),
        ("iv wrong shape", dict(y=y, a=a, method="iv", instruments=a[:2]), r"instruments must have the shape"),
        ("iv non-finite", dict(y=y, a=a, method="iv", instruments=nan_z), r"instruments contains NaN"),
        ("iv zero instrument", dict(y=y, a=a, method="iv", instruments=a * [[1], [0], [1]]),
         r"instrument\(s\) \[1\] are identically zero"),
        ("corrected without gram", dict(y=y, a=a, method="corrected"), r"noise_gram .* required"),
        ("corrected wrong shape", dict(y=y, a=a, method="corrected", noise_gram=np.zeros((2, 2))),
         r"noise_gram must be \(3, 3\)"),
        ("corrected gram as large as signal", dict(y=y, a=a, method="corrected", noise_gram=1.01 * a @ a.T),
         r"noise_gram: A\^T A - G is not positive definite.*as large as the signal"),
    ]


@pytest.mark.parametrize("case", _bad_cases(), ids=lambda c: c[0])
def test_bad_input_is_rejected_naming_the_argument(case):
    _, kwargs, match = case
    with pytest.raises(ValueError, match=match):
        estimation.linear_estimate(**kwargs)


def test_combine_joint_rejects_unequal_lengths_and_empty_input():
    y, a = _rotation(60)
    long = estimation.linear_estimate(y, a)
    short = estimation.linear_estimate(y[:-10], a[:, :-10])
    with pytest.raises(ValueError, match="same number of samples"):
        estimation.combine_joint([long, short])
    with pytest.raises(ValueError, match="estimates"):
        estimation.combine_joint([])
    with pytest.raises(ValueError, match="same number of parameters"):
        estimation.combine_joint([long, estimation.linear_estimate(y, a[:2])])
