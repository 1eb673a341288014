"""Least-squares TTL estimation numerics on synthetic regressors with known truth."""

import numpy as np
import pytest

from tqpipe import estimation
from tqpipe.rng import stream_rng
from tqpipe.tdi import DelayModel, load_catalogue
from tqpipe.testing import toy

FS = 5.0
BAND = (0.1, 1.0)


def _regressors(rng, p, n):
    """Correlated, coloured regressors like closed-loop angles through a channel."""
    white = rng.standard_normal((p, n))
    mix = np.eye(p) + 0.6 * rng.standard_normal((p, p)) / np.sqrt(p)
    base = mix @ white
    return np.cumsum(base, axis=1) * 1e-9 + base * 3e-10  # red + white, rad-like scale


def test_noiseless_recovery_to_1e_6():
    rng = stream_rng(1, "test", "noiseless")
    a = _regressors(rng, 12, 20000)
    truth = rng.uniform(-3e-3, 3e-3, 12)
    fit = estimation.fit(a.T @ truth, a, FS, BAND, edge=100.0)
    np.testing.assert_allclose(fit.estimate, truth, rtol=1e-6)
    assert fit.condition_number >= 1.0


def test_sigma_matches_scatter_and_fisher_is_close_for_exact_regressors():
    p, n = 6, 20000
    a = _regressors(stream_rng(2, "test", "design"), p, n)
    truth = np.linspace(-2e-3, 2e-3, p)
    noise_asd = 1e-13  # white, per sqrt(Hz)
    ests, sigmas, fishers = [], [], []
    for seed in range(24):
        noise = stream_rng(seed, "test", "noise").standard_normal(n) * noise_asd * np.sqrt(FS / 2)
        fit = estimation.fit(a.T @ truth + noise, a, FS, BAND, edge=100.0)
        ests.append(fit.estimate)
        sigmas.append(fit.sigma)
        fishers.append(fit.fisher_sigma)
    scatter = np.std(ests, axis=0, ddof=1)
    ratio = np.mean(sigmas, axis=0) / scatter
    assert np.all((ratio > 0.67) & (ratio < 1.5)), ratio
    # unbiased within the scatter
    assert np.all(np.abs(np.mean(ests, axis=0) - truth) < 3 * scatter / np.sqrt(24) + 1e-18)
    # exact regressors and Gaussian noise: LS attains the Cramér–Rao bound (within ~30 %)
    np.testing.assert_allclose(np.mean(fishers, axis=0), np.mean(sigmas, axis=0), rtol=0.3)


def test_noisy_regressors_bias_the_estimate_toward_zero():
    """Errors in variables: LS shrinks by var(signal) / (var(signal) + var(noise)) in band."""
    rng = stream_rng(3, "test", "eiv")
    n = 20000
    a = _regressors(rng, 1, n)
    sensing = rng.standard_normal((1, n)) * np.std(estimation.bandpass(a, FS, BAND))
    cut = slice(500, n - 500)
    var_s = np.var(estimation.bandpass(a, FS, BAND)[0, cut])
    var_n = np.var(estimation.bandpass(sensing, FS, BAND)[0, cut])
    fit = estimation.fit(a[0] * 2e-3, a + sensing, FS, BAND, edge=100.0)
    assert fit.estimate[0] == pytest.approx(2e-3 * var_s / (var_s + var_n), rel=0.05)
    assert fit.estimate[0] < 0.85 * 2e-3


def test_ivw_combination():
    t1, t2 = np.array([1.0, 2.0]), np.array([3.0, 2.0])
    c = np.diag([1.0, 4.0])
    mean, cov = estimation.combine_ivw([t1, t2], [c, c])
    np.testing.assert_allclose(mean, [2.0, 2.0])
    np.testing.assert_allclose(cov, c / 2)


@pytest.mark.parametrize("band", [(0.0, 1.0), (0.5, 0.1), (0.1, 2.5), (0.1, np.nan)])
def test_band_outside_nyquist_is_rejected(band):
    a = np.ones((2, 1000))
    with pytest.raises(ValueError, match="band"):
        estimation.fit(np.ones(1000), a, FS, band)


def test_nan_in_regressors_is_rejected_before_fitting():
    a = _regressors(stream_rng(4, "t"), 3, 5000)
    a[1, 777] = np.nan
    with pytest.raises(ValueError, match=r"regressors contains NaN.*\(1, 777\)"):
        estimation.fit(np.zeros(5000), a, FS, BAND)


def test_weighted_sum_is_the_matrix_product_with_bits_independent_of_the_other_rows():
    """The models θ·R: a row's bits must not depend on how many models are formed with it
    (a BLAS product's blocking makes them depend on the shape, which broke one-job-per-band
    identity)."""
    rng = stream_rng(6, "test", "weighted_sum")
    regs = rng.standard_normal((48, 3001)) * 1e-11
    theta = rng.uniform(-3e-3, 3e-3, (17, 48))
    models = estimation.weighted_sum(theta, regs)
    np.testing.assert_allclose(models, theta @ regs, rtol=0, atol=1e-13 * np.abs(theta @ regs).max())
    for k in (0, 5, 16):
        assert np.array_equal(estimation.weighted_sum(theta[k], regs)[0], models[k])
        assert np.array_equal(estimation.weighted_sum(theta[k:k + 3], regs)[0], models[k])
    with pytest.raises(ValueError, match="do not match"):
        estimation.weighted_sum(theta[:, :47], regs)


def test_weighted_regressors_are_the_fitted_model_through_the_channel():
    """build_regressors(weights=θ) — one pass per η — equals θ·(48 regressors), exactly as linear."""
    from tqpipe.tdi import DelayModel, load_catalogue

    n = 4000
    rng = stream_rng(5, "test", "weighted")
    eta, phi = rng.standard_normal((2, 6, n)) * 1e-8
    dt = np.arange(n) / FS - n / (2 * FS)
    ltt = np.full((6, n), 0.5777) + 1e-6 * rng.standard_normal((6, 1))
    dm = DelayModel(ltt, FS)
    theta = rng.uniform(-3e-3, 3e-3, 48)
    for name in ("C3_14_r2", "X"):
        comb = load_catalogue()[name]
        reg, sl = estimation.build_regressors(comb, eta, phi, dt, dm, 31)
        model, sl_w = estimation.build_regressors(comb, eta, phi, dt, dm, 31, weights=theta)
        assert sl_w == sl and model.shape == (1, reg.shape[1])
        np.testing.assert_allclose(model[0], theta @ reg, rtol=0, atol=1e-12 * np.abs(theta @ reg).max())
    with pytest.raises(ValueError, match="weights must have shape"):
        estimation.build_regressors(comb, eta, phi, dt, dm, 31, weights=theta[:3])
    # several angle sets in one pass, several models in one pass: the same numbers
    sets, _ = estimation.build_regressors(comb, np.stack([eta, 2 * phi]), np.stack([phi, eta]), dt, dm, 31)
    np.testing.assert_allclose(sets[0], reg, rtol=0, atol=1e-12 * np.abs(reg).max())
    second, _ = estimation.build_regressors(comb, 2 * phi, eta, dt, dm, 31)
    np.testing.assert_allclose(sets[1], second, rtol=0, atol=1e-12 * np.abs(second).max())
    models, _ = estimation.build_regressors(comb, eta, phi, dt, dm, 31, weights=np.stack([theta, -theta / 3]))
    np.testing.assert_allclose(models, np.stack([theta @ reg, -theta @ reg / 3]), rtol=0,
                               atol=1e-12 * np.abs(theta @ reg).max())


def test_separate_regressor_sets_have_the_bits_of_the_stacked_ones():
    """channel_regressors(separate=True): one array per angle set, each its own allocation, with
    the bits of the stacked (S, 48, n) result, for the linear and the quadratic model."""
    from tqpipe.estimation.regressors import FilteredAngles, channel_regressors

    fs, n = 5.0, 4000
    rng = np.random.default_rng(11)
    ltt = toy.toy_delays(n, fs)
    delays = DelayModel(ltt, fs)
    sets = {k: (rng.standard_normal((6, n)) * 1e-8, rng.standard_normal((6, n)) * 1e-8) for k in ("a", "b", "c")}
    angles = FilteredAngles(sets, np.arange(n) / fs - 100.0, None)
    comb = load_catalogue()["C3_14_r1"]
    for model in ("linear", "quadratic"):
        stacked, sl = channel_regressors(comb, angles, ["a", "b", "c"], delays, 21, model)
        apart, sl2 = channel_regressors(comb, angles, ["a", "b", "c"], delays, 21, model, separate=True)
        assert sl2 == sl and len(apart) == 3 and not np.shares_memory(apart[0], apart[1])
        for j in range(3):
            assert apart[j].tobytes() == stacked[j].tobytes(), (model, j)
