"""The frequency-domain GLS (Whittle) estimator fd: unbiased, efficient, joint over channels,
errors-in-variables correction, input checks.

Synthetic truth throughout: a fixed design (random-walk + white "angles" and a drift term), per
seed a new realisation of red + white noise of known PSD. Statistical checks compare the mean
over seeds with its standard error and the scatter over seeds with the Fisher σ.
"""

import numpy as np
import pytest
from scipy import signal, stats

from tqpipe import estimation
from tqpipe.estimation.frequency import FdOptions, fd_estimate
from tqpipe.rng import stream_rng

FS = 2.0
N = 8192
BAND = (4.0e-3, 0.9)
OPTIONS = FdOptions(band=BAND, iterations=3, smooth_bins=32, window=("tukey", 0.1))
THETA = np.array([2.0, -1.5, 1.0, 2.5, -3.0])  # 4 "angle" coefficients and one drift
SEEDS = 160
T = (np.arange(N) - N / 2) / FS


def _angles(rng, k, n=N, walk=1e-2):
    """Correlated random-walk + white angles (rad-like units scaled to O(1))."""
    base = (np.eye(k) + 0.6 * rng.standard_normal((k, k)) / np.sqrt(k)) @ rng.standard_normal((k, n))
    return np.cumsum(base, axis=1) * walk + base * 3e-2


def _design(ang):
    """Four angle regressors and the drift term of the first: (5, n)."""
    return np.vstack([ang, ang[0] * T / (N / FS)])


def _red_white(rng, n=N):
    """Known PSD: AR(1) red (pole 0.99) plus white."""
    return 0.3 * signal.lfilter([1.0], [1.0, -0.99], rng.standard_normal(n)) + 0.3 * rng.standard_normal(n)


@pytest.fixture(scope="module")
def controlled():
    a = _design(_angles(stream_rng(1, "fd", "design"), 4))
    fd, fisher, ls_hf, ls_band = [], [], [], []
    for seed in range(SEEDS):
        y = THETA @ a + _red_white(stream_rng(seed, "fd", "noise"))
        est = fd_estimate(y[None], a[None], FS, OPTIONS)
        fd.append(est.estimate)
        fisher.append(est.fisher_sigma)
        yy, aa = estimation.prepare(y, a, FS, (0.1, 0.9))  # the pipeline's hf band
        ls_hf.append(estimation.linear_estimate(yy, aa, "ls").estimate)
        yy, aa = estimation.prepare(y, a, FS, BAND, edge=1000.0)  # fd's band, a shorter edge cut
        ls_band.append(estimation.linear_estimate(yy, aa, "ls").estimate)
    return np.array(fd), np.array(fisher), np.array(ls_hf), np.array(ls_band), est


def test_fd_is_unbiased(controlled):
    fd = controlled[0]
    z = (fd.mean(axis=0) - THETA) / (fd.std(axis=0, ddof=1) / np.sqrt(SEEDS))
    print(f"\nfd bias / standard error: {np.round(z, 2)}")
    assert np.all(np.abs(z) < 2.0), z


def test_fd_scatter_matches_its_fisher_sigma(controlled):
    fd, fisher = controlled[0], controlled[1]
    ratio = fd.std(axis=0, ddof=1) / fisher.mean(axis=0)
    print(f"\nfd scatter / Fisher σ: {np.round(ratio, 3)}")
    assert np.all(ratio < 1.2) and np.all(ratio > 0.8), ratio


def test_fd_scatters_less_than_band_limited_least_squares(controlled):
    fd, _, ls_hf, ls_band, _ = controlled
    hf = fd.std(axis=0, ddof=1) / ls_hf.std(axis=0, ddof=1)
    band = fd.std(axis=0, ddof=1) / ls_band.std(axis=0, ddof=1)
    print(f"\nfd scatter / LS scatter, LS in 0.1-0.9 Hz: {np.round(hf, 3)}; LS in fd's band: {np.round(band, 4)}")
    # the F test of equal variances at 160 seeds: 0.8 is ~2.8 standard errors below 1
    assert np.all(hf < 0.97), hf
    assert np.all(band < 0.2), band


def test_fd_result_carries_the_band_and_the_noise_spectrum(controlled):
    est = controlled[4]
    assert est.band == BAND and est.iterations == 3 and not est.eiv_corrected
    assert est.n_bins == est.frequency.size and est.frequency[0] >= BAND[0] and est.frequency[-1] <= BAND[1]
    assert est.residual.shape == (1, N) and est.covariance.shape == (5, 5)
    np.testing.assert_allclose(est.covariance, est.fisher_covariance)
    # the noise PSD used in the last fit against the known one: AR(1) red + white, one-sided
    f = est.frequency
    z = np.exp(-2j * np.pi * f / FS)
    known = 2 / FS * (0.09 / np.abs(1 - 0.99 * z) ** 2 + 0.09)
    ratio = est.noise_spectrum[:, 0, 0].real / known
    mid = (f > 0.02) & (f < 0.8)  # away from the smoothing's edge bias
    assert 0.8 < np.median(ratio[mid]) < 1.2 and np.percentile(ratio[mid], 95) < 2.0


def test_weighting_matters_unweighted_start_is_worse(controlled):
    """iterations = 0 is unweighted frequency-domain LS: scatter well above fd's (and its
    "Fisher" with S = I is not a covariance of anything)."""
    a = _design(_angles(stream_rng(1, "fd", "design"), 4))
    plain = np.array([fd_estimate((THETA @ a + _red_white(stream_rng(s, "fd", "noise")))[None], a[None], FS,
                                  FdOptions(BAND, 0, 32, ("tukey", 0.1))).estimate for s in range(40)])
    ratio = controlled[0][:40].std(axis=0, ddof=1) / plain.std(axis=0, ddof=1)
    print(f"\nfd / unweighted scatter: {np.round(ratio, 3)}")
    assert np.all(ratio < 0.5), ratio


# ----------------------------------------------------------------------------- joint channels

JOINT_SEEDS = 100
JOINT_OPTIONS = FdOptions(band=BAND, iterations=3, smooth_bins=64, window=("tukey", 0.1))


def test_joint_fit_of_channels_with_shared_noise_beats_each_channel():
    """Two channels see the same angles through different mixtures; their noise is mostly one
    shared red process (correlation ~0.99 at low frequency). The joint fit uses the difference."""
    ang = _angles(stream_rng(2, "fd", "joint-design"), 4)
    a1 = _design(ang)
    a2 = _design(np.roll(ang, 1, axis=0) * np.array([[1.0], [-0.7], [1.3], [0.8]]))
    a = np.stack([a1, a2])
    joint, single = [], []
    sig = []
    for seed in range(JOINT_SEEDS):
        rng = stream_rng(seed, "fd", "joint-noise")
        shared = _red_white(rng)
        y = np.stack([THETA @ a1 + shared + 0.05 * rng.standard_normal(N),
                      THETA @ a2 + shared + 0.05 * rng.standard_normal(N)])
        j = fd_estimate(y, a, FS, JOINT_OPTIONS, each_channel=True)
        s = j.channels
        joint.append(j.estimate)
        single.append([e.estimate for e in s])
        sig.append(j.fisher_sigma)
    joint, single = np.array(joint), np.array(single)
    sj = joint.std(axis=0, ddof=1)
    ss = single.std(axis=0, ddof=1)  # (channel, param)
    print(f"\njoint / best single scatter: {np.round(sj / ss.min(axis=0), 3)}; joint scatter / Fisher σ: "
          f"{np.round(sj / np.mean(sig, axis=0), 3)}")
    assert np.all(sj < 0.5 * ss.min(axis=0))
    # the Fisher σ uses the estimated 2x2 spectra: their inverse is biased by ~ν/(ν-C) and
    # the noisy weights cost efficiency, more so in the nearly singular shared-noise direction
    # the joint gain comes from, and the fit absorbs noise coherently where the regressors are
    # strong (measured 1.1-1.35 at 32 bins, 1.07-1.19 at 64, converged after 3 iterations)
    ratio = sj / np.mean(sig, axis=0)
    assert np.all((ratio > 0.8) & (ratio < 1.35)), ratio
    z = (joint.mean(axis=0) - THETA) / (sj / np.sqrt(JOINT_SEEDS))
    assert np.all(np.abs(z) < stats.t.ppf(1 - 0.05 / 10, JOINT_SEEDS - 1)), z


# ----------------------------------------------------------------------------- errors in variables

def test_regressor_noise_biases_plain_fd_and_the_correction_removes_it():
    """Sensing noise on the regressors (in-band variance ~0.3 of the signal, red, correlated):
    plain fd shrinks θ toward 0; with G from an independent simulated noise realisation
    (tapered, transformed and weighted like the data) it is unbiased to first order. The
    second-order (Jensen) bias of (N - G)^-1 grows when the information sits in few bins:
    with five times redder angles (random-walk step 1e-2) the corrected shrinkage measured
    1.024 (2.1 σ); here (3e-3) 1.012."""
    k, seeds = 4, 40
    ang = _angles(stream_rng(7, "fd", "eiv-design"), k, walk=3e-3)
    a_true = _design(ang)
    mix = np.eye(k) + 0.4 * stream_rng(3, "fd", "eiv-mix").standard_normal((k, k)) / np.sqrt(k)

    def sensing(rng):
        e = signal.lfilter([1.0], [1.0, -0.9], mix @ rng.standard_normal((k, N)), axis=1) * 0.006
        return _design(e)  # propagated like the angles: the drift row is the noise times t

    e_cal = sensing(stream_rng(0, "fd", "eiv-cal"))
    nsr = np.var(estimation.bandpass(e_cal, FS, (0.01, 0.9)), axis=1) / np.var(
        estimation.bandpass(a_true, FS, (0.01, 0.9)), axis=1)
    print(f"\nEIV: regressor noise / signal variance, 0.01-0.9 Hz: {np.round(nsr, 3)}")
    plain, corr, sig = [], [], []
    for seed in range(seeds):
        rng = stream_rng(seed, "fd", "eiv")
        a = a_true + sensing(rng)
        y = THETA @ a_true + 0.3 * rng.standard_normal(N)
        sim = sensing(stream_rng(seed, "fd", "eiv-sim"))  # noise-only simulation: measured = noise
        plain.append(fd_estimate(y[None], a[None], FS, OPTIONS).estimate)
        c = fd_estimate(y[None], a[None], FS, OPTIONS, regressor_noise=(sim[None], sim[None]))
        assert c.eiv_corrected
        corr.append(c.estimate)
        sig.append(c.sigma)
    plain, corr = np.array(plain), np.array(corr)

    def shrink(est):
        s = est @ THETA / (THETA @ THETA)
        return s.mean(), (s.mean() - 1) / (s.std(ddof=1) / np.sqrt(seeds))

    (sp, zp), (sc, zc) = shrink(plain), shrink(corr)
    zpar = (corr.mean(axis=0) - THETA) / (corr.std(axis=0, ddof=1) / np.sqrt(seeds))
    print(f"\nEIV: plain fd shrinkage {sp:.4f} ({zp:.1f} σ), corrected {sc:.4f} ({zc:.2f} σ), "
          f"corrected per-parameter bias {np.round(zpar, 2)} σ")
    assert zp < -5 and sp < 0.95
    assert abs(zc) < 2.0
    assert np.all(np.abs(zpar) < stats.t.ppf(1 - 0.05 / 10, seeds - 1)), zpar


# ----------------------------------------------------------------------------- bad input

@pytest.fixture(scope="module")
def small():
    rng = stream_rng(4, "fd", "small")
    a = _design(_angles(rng, 4))
    return (THETA @ a + _red_white(rng))[None], a[None]


def test_bad_shapes_name_the_argument(small):
    y, a = small
    with pytest.raises(ValueError, match=r"^y must be \(C, n\)"):
        fd_estimate(y[0], a, FS, OPTIONS)
    with pytest.raises(ValueError, match=r"^a must be \(C, p, n\)"):
        fd_estimate(y, a[0], FS, OPTIONS)
    with pytest.raises(ValueError, match="a has 2 channels, y has 1"):
        fd_estimate(y, np.concatenate([a, a]), FS, OPTIONS)
    with pytest.raises(ValueError, match=r"channel 0: y .* and a .*"):
        fd_estimate(y, a[:, :, :-1], FS, OPTIONS)
    with pytest.raises(ValueError, match=r"regressor_noise\[1\] must be 1 channels"):
        fd_estimate(y, a, FS, OPTIONS, regressor_noise=(a, a[:, :2]))
    with pytest.raises(ValueError, match="regressor_noise must be a pair"):
        fd_estimate(y, a, FS, OPTIONS, regressor_noise=a)
    with pytest.raises(ValueError, match=r"a: regressor\(s\) \[2\] are identically zero"):
        zero = a.copy()
        zero[0, 2] = 0.0
        fd_estimate(y, zero, FS, OPTIONS)


def test_nan_names_the_argument_and_index(small):
    y, a = small
    bad = y.copy()
    bad[0, 17] = np.nan
    with pytest.raises(ValueError, match=r"y\[0\] contains NaN or inf \(first at index \(0, 17\)\)"):
        fd_estimate(bad, a, FS, OPTIONS)
    bad = a.copy()
    bad[0, 3, 5] = np.inf
    with pytest.raises(ValueError, match=r"a\[0\] contains NaN"):
        fd_estimate(y, bad, FS, OPTIONS)
    with pytest.raises(ValueError, match=r"regressor_noise\[0\]\[0\] contains NaN"):
        fd_estimate(y, a, FS, OPTIONS, regressor_noise=(bad, a))


@pytest.mark.parametrize("band", [(0.0, 0.5), (0.1, 1.0), (0.5, 0.1), (0.1, 2.0), (np.nan, 0.5)])
def test_band_outside_the_open_interval_is_an_error(small, band):
    y, a = small
    with pytest.raises(ValueError, match=r"options.band = .* must satisfy 0 < low < high < fs/2 = 1.0 Hz"):
        fd_estimate(y, a, FS, FdOptions(band, 3, 32, ("tukey", 0.1)))


def test_bad_options_are_errors(small):
    y, a = small
    with pytest.raises(ValueError, match="options.iterations"):
        fd_estimate(y, a, FS, FdOptions(BAND, -1, 32, "hann"))
    with pytest.raises(ValueError, match="options.smooth_bins"):
        fd_estimate(y, a, FS, FdOptions(BAND, 3, 0, "hann"))
    with pytest.raises(ValueError, match="options.window 'nosuchwindow'"):
        fd_estimate(y, a, FS, FdOptions(BAND, 3, 32, "nosuchwindow"))
    with pytest.raises(ValueError, match="too few for 5 parameters"):
        fd_estimate(y, a, FS, FdOptions((0.5, 0.5001), 3, 32, "hann"))
    with pytest.raises(ValueError, match="fs must be a positive number"):
        fd_estimate(y, a, -1.0, OPTIONS)


def test_spectrum_smoothing_leaves_the_bin_out_and_keeps_the_dynamic_range():
    from tqpipe.estimation.frequency import _smooth

    x = np.arange(1.0, 21.0)
    s = _smooth(x, 4)  # bins k-2..k+1 without k; at the edges only those inside
    assert s[10] == pytest.approx((9 + 10 + 12) / 3) and s[0] == pytest.approx((2.0) / 1)
    assert s[19] == pytest.approx((18 + 19) / 2)
    # 18 decades of power: a running-sum difference would leave rounding noise of the large
    # values (~1e-4 here) where the small ones are
    red = np.r_[np.full(50, 1e12), np.full(50, 1e-6)]
    np.testing.assert_allclose(_smooth(red, 8)[60:], 1e-6, rtol=1e-12)


@pytest.mark.parametrize("n_chan, q", [(1, 48), (3, 48), (4, 1)])
def test_bin_weighting_gives_the_bits_of_the_einsum_it_replaces(n_chan, q):
    """Z_k = W_k R_k: the products and their order of the einsum, for full weights, the identity
    of fd's first fit (a broadcast view) and exact zeros, in either memory order of the spectra."""
    from tqpipe.estimation.binwise import weighted_spectra

    rng = np.random.default_rng(3)
    m = 1001
    right = rng.standard_normal((n_chan, q, m)) * 1e3 + 1j * rng.standard_normal((n_chan, q, m)) * 1e-9
    right[0, 0, :5] = -0.0
    full = rng.standard_normal((m, n_chan, n_chan)) + 1j * rng.standard_normal((m, n_chan, n_chan))
    identity = np.broadcast_to(np.eye(n_chan, dtype=complex), (m, n_chan, n_chan))
    # the same spectra with the rows contiguous bin by bin, as a mask along the bins leaves them
    bin_major = np.ascontiguousarray(right.transpose(0, 2, 1)).transpose(0, 2, 1)
    for weight in (full, identity):
        ref = np.einsum("kcd,dqk->cqk", weight, right)
        for spectra in (right, bin_major):
            z = weighted_spectra(weight, spectra)
            assert z.flags.c_contiguous and z.tobytes() == np.ascontiguousarray(ref).tobytes()
    with pytest.raises(ValueError, match="weight must be"):
        weighted_spectra(full[:-1], right)


def test_interleaved_products_are_the_real_part_of_the_complex_ones():
    """One real GEMM on the interleaved parts gives Re(X Z^H) (the sandwich's and fd's products)
    to rounding, for a contiguous array and a cut of the bins; a strided view is copied, not
    misread."""
    from tqpipe.estimation.spectral import interleaved

    rng = np.random.default_rng(4)
    x = rng.standard_normal((5, 300)) + 1j * rng.standard_normal((5, 300))
    z = rng.standard_normal((3, 300)) + 1j * rng.standard_normal((3, 300))
    want = (x @ z.conj().T).real
    np.testing.assert_allclose(interleaved(x) @ interleaved(z).T, want, rtol=1e-12, atol=1e-12)
    assert np.shares_memory(interleaved(x), x)
    cut = x[:, ::2]  # stride 2: copied before the view
    np.testing.assert_allclose(interleaved(cut) @ interleaved(z[:, ::2]).T, (cut @ z[:, ::2].conj().T).real,
                               rtol=1e-12, atol=1e-12)
