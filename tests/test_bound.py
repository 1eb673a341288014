"""Cramér–Rao residual bound: the weights reproduce the covariance, the bound PSD equals the
mean PSD of residuals drawn from that covariance, and the data length meets the requirement
where the algebra says."""

import numpy as np
import pytest

from tqpipe.estimation.bound import SECONDS_PER_DAY, bound_asd, bound_weights, days_to_requirement
from tqpipe.rng import stream_rng
from tqpipe.spectra import log_asd

FS = 5.0


def _spd(p, rng):
    m = rng.standard_normal((p, p))
    return m @ m.T + 0.1 * np.eye(p)


def test_weights_reproduce_the_covariance_also_when_singular():
    rng = stream_rng(1, "test", "bound")
    c = _spd(6, rng)
    w = bound_weights(c)
    np.testing.assert_allclose(w.T @ w, c, rtol=0, atol=1e-12 * np.abs(c).max())
    v = rng.standard_normal((6, 2))
    low_rank = v @ v.T
    w2 = bound_weights(low_rank)
    assert w2.shape == (2, 6)
    np.testing.assert_allclose(w2.T @ w2, low_rank, rtol=0, atol=1e-12 * np.abs(low_rank).max())


def test_bad_covariances_are_refused():
    with pytest.raises(ValueError, match="square"):
        bound_weights(np.ones((2, 3)))
    with pytest.raises(ValueError, match="NaN"):
        bound_weights(np.array([[1.0, np.nan], [np.nan, 1.0]]))
    with pytest.raises(ValueError, match="not positive semi-definite"):
        bound_weights(np.diag([1.0, -0.5]))


def test_bound_psd_is_the_mean_psd_of_residuals_drawn_from_the_covariance():
    """sum_i PSD(w_i . R) = E_{dtheta ~ N(0, C)} PSD(dtheta . R), checked by drawing dtheta."""
    rng = stream_rng(2, "test", "bound")
    p, n = 4, 2**14
    t = np.arange(n) / FS
    # coloured regressors with different spectra, the first two sharing most of their content
    # (as RX and TX regressors of one angle do): a fixed realisation
    common = np.cumsum(rng.standard_normal(n)) * 1e-2
    regs = np.array([common + 0.1 * rng.standard_normal(n), common + 0.1 * rng.standard_normal(n),
                     np.sin(2 * np.pi * 0.3 * t) + 0.1 * rng.standard_normal(n), np.diff(rng.standard_normal(n + 1))])
    corr = np.eye(p)
    corr[0, 1] = corr[1, 0] = -0.95  # anti-correlated errors of the shared part
    corr[2, 3] = corr[3, 2] = 0.3
    sd = np.array([0.1, 0.12, 0.05, 0.2])
    c = corr * np.outer(sd, sd)
    f, a = log_asd(bound_weights(c) @ regs, FS, fmin=1e-2)
    bound = np.sum(a**2, axis=0)
    draws = rng.multivariate_normal(np.zeros(p), c, size=400)
    _, ad = log_asd(draws @ regs, FS, fmin=1e-2)
    mean_psd = np.mean(ad**2, axis=0)
    # 400 draws: the sample mean of a scaled chi2 with >= 1 dof scatters by < 3*sqrt(2/400) = 21 %
    np.testing.assert_allclose(mean_psd, bound, rtol=0.21)
    # the diagonal alone (independent errors) is a different number: the test can tell them apart
    _, a_diag = log_asd(np.sqrt(np.diag(c))[:, None] * regs, FS, fmin=1e-2)
    assert np.max(np.abs(np.sum(a_diag**2, axis=0) / bound - 1)) > 0.3


def test_days_to_requirement_follows_one_over_t():
    r = np.full(5, 3e-13)
    day = SECONDS_PER_DAY
    # error 4 r^2 after one day, no floor: four days
    assert days_to_requirement(4 * r**2, np.zeros(5), r, day) == pytest.approx(4.0)
    # floor 3/4 of r^2 leaves a quarter for the error: r^2 needs 4 days
    assert days_to_requirement(r**2, 0.75 * r**2, r, day) == pytest.approx(4.0)
    # the worst frequency decides
    e = np.array([0.1, 0.2, 9.0, 0.3, 0.1]) * r**2
    assert days_to_requirement(e, np.zeros(5), r, 0.5 * day) == pytest.approx(4.5)
    # a floor at the requirement: never
    assert days_to_requirement(0.1 * r**2, np.array([0, 0, 1.0, 0, 0]) * r**2, r, day) == float("inf")
    np.testing.assert_allclose(bound_asd(4 * r**2, 5 * r**2), 3 * r)


def test_days_to_requirement_refuses_bad_input():
    r = np.full(3, 3e-13)
    with pytest.raises(ValueError, match="same non-empty 1-D shape"):
        days_to_requirement(np.ones(2), np.ones(3), r, 1.0)
    with pytest.raises(ValueError, match="duration"):
        days_to_requirement(np.ones(3), np.ones(3), r, 0.0)
    with pytest.raises(ValueError, match="non-negative"):
        bound_asd(-np.ones(3), np.ones(3))


def test_the_feasibility_figure_is_drawn_only_when_fd_gives_a_bound():
    """Only fd's Fisher matrix makes a bound: without fd the report draws no feasibility map
    (an empty map would stop the report job)."""
    from tqpipe.stages.report import residual_figures

    stems = ["single_off_C3_14_hf", "single_off_C3_14_lf"]
    assert "feasibility_map" not in residual_figures(stems, {}, ["ls"])
    assert "feasibility_map" not in residual_figures(stems, {}, None)
    assert residual_figures(stems, {}, ["ls", "fd"])["feasibility_map"] == stems


def test_bound_spectra_from_the_shared_noise_pass_equal_their_own_passes():
    """With the sensing-noise table the bound takes the regressors' co-spectra from the 96-row
    pass that also gives the noise's, and the floor as θᵀS_EEθ; without it each has its own pass
    (48 rows; θ·E through the channel). Both give the same numbers, and the noise blocks are
    the noise's (far below the regressors' at low frequencies here), not the regressors' block."""
    from tqpipe import estimation
    from tqpipe.study.feasibility import BoundInputs, ChannelSpectra
    from tqpipe.tdi import DelayModel, load_catalogue

    n, fs = 24000, 5.0
    rng = stream_rng(21, "test", "bound-spectra")
    true = tuple(np.cumsum(rng.standard_normal((2, 6, n)), axis=-1) * 1e-9)
    measured = tuple(t + 1e-9 * rng.standard_normal((6, n)) for t in true)
    dt = np.arange(n) / fs - n / (2 * fs)
    dm = DelayModel(np.full((6, n), 0.5777) + 1e-6 * rng.standard_normal((6, 1)), fs)
    combs = {c: load_catalogue()[c] for c in ("X", "Y", "Z")}
    regs = {c: estimation.build_regressors(comb, *measured, dt, dm, 31) for c, comb in combs.items()}
    inputs = BoundInputs(combs, regs, measured, true, dt, dm, 31, None, rng.uniform(-3e-3, 3e-3, 48))
    asd_kw = {"fmin": 1e-3, "fmax": 1.0}
    window = {"ref": (np.zeros(n), slice(0, n))}
    shared, own = (ChannelSpectra(inputs, window, fs, asd_kw, with_noise=w) for w in (True, False))
    for c in combs:
        np.testing.assert_allclose(shared.cross(c), own.cross(c), rtol=0, atol=1e-12 * np.abs(own.cross(c)).max())
        np.testing.assert_allclose(shared.floor(c), own.floor(c), rtol=1e-9)
    s_ee, s_re = shared.noise_cross("X")
    diag = np.einsum("bpp->b", shared.cross("X"))
    # the random-walk angles dominate the white sensing noise at low frequencies
    assert np.einsum("bpp->b", s_ee)[0] < 1e-3 * diag[0]
    assert np.abs(s_re - shared.cross("X")).max() > 0.01 * np.abs(shared.cross("X")).max()
