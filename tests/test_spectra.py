"""Log-frequency ASD estimator against known spectra."""

import numpy as np
import pytest

from tqpipe.rng import stream_rng
from tqpipe.spectra import HIGH_DYNAMIC_RANGE, log_asd

FS = 5.0


def test_white_noise_level_over_the_band():
    n = 432000
    x = stream_rng(1, "spectra", "white").standard_normal(n) * 3.0 * np.sqrt(FS / 2)  # 3 /Hz^1/2
    f, a = log_asd(x, FS, fmin=1e-4)
    assert f[0] < 2e-4 and f[-1] > 2.0
    assert np.median(a) == pytest.approx(3.0, rel=0.03)
    assert np.all(np.abs(a / 3.0 - 1) < 0.6)


def test_steep_red_spectrum_with_nyquist_excess_is_not_leaked():
    """ASD ∝ f^-2 over 9 decades of power plus a large bump near Nyquist."""
    n = 2**18
    freqs = np.fft.rfftfreq(n, 1 / FS)
    model = np.where(freqs > 0, 1e-12 * (1e-2 / np.maximum(freqs, 1e-4)) ** 2, 0.0)
    model += 1e-6 * (freqs > 2.2)  # out-of-band junk, like interpolation error near Nyquist
    rng = stream_rng(2, "spectra", "red")
    spec = model * np.sqrt(n * FS / 4) * (rng.standard_normal(freqs.size) + 1j * rng.standard_normal(freqs.size))
    x = np.fft.irfft(spec, n)
    f, a = log_asd(x, FS, fmin=1e-3, fmax=1.5, **HIGH_DYNAMIC_RANGE)
    truth = 1e-12 * (1e-2 / f) ** 2
    assert np.median(a / truth) == pytest.approx(1.0, rel=0.1)
    assert np.max(a / truth) < 2.0
    # the default window leaks the Nyquist bump into the band by orders of magnitude
    f2, a2 = log_asd(x, FS, fmin=1e-3, fmax=1.5)
    assert np.max(a2 / (1e-12 * (1e-2 / f2) ** 2)) > 10


def test_bad_input():
    with pytest.raises(ValueError, match="NaN"):
        log_asd(np.full(100, np.nan), FS)
    with pytest.raises(ValueError, match="at least 16"):
        log_asd(np.ones(4), FS)


@pytest.mark.parametrize("nseg, window", [(16, "nuttall"), (17, "nuttall"), (1023, ("kaiser", 30.0)), (4096, "hann")])
def test_vectorised_welch_equals_scipy(nseg, window):
    """The segment-vectorised Welch is scipy's estimate (linear detrend, 50 % overlap)."""
    from scipy import signal

    from tqpipe.spectra import welch

    x = np.cumsum(stream_rng(3, "spectra", "welch").standard_normal((2, 20001)), axis=1)
    f0, p0 = signal.welch(x, fs=FS, window=window, nperseg=nseg, noverlap=nseg // 2, detrend="linear", axis=-1)
    f1, p1 = welch(x, FS, nseg, window)
    np.testing.assert_array_equal(f0, f1)
    np.testing.assert_allclose(p1, p0, rtol=1e-10)


def test_fast_length_is_13_smooth_and_close():
    from tqpipe.spectra import fast_length

    for n in (428911, 216000, 20000, 17, 1):
        m = fast_length(n)
        r = m
        for p in (2, 3, 5, 7, 11, 13):
            while r % p == 0:
                r //= p
        assert r == 1 and m <= n and (n < 100 or m >= 0.998 * n), (n, m)
    assert fast_length(428911) < 428911  # 7 * 71 * 863 is not smooth
    with pytest.raises(ValueError):
        fast_length(0)


def test_cross_spectra_give_the_psd_of_every_combination():
    """w^T S w of log_cross_psd / tdi_cross_psd is the squared log_asd / tdi_asd of w·x (the
    Cramér–Rao error term is computed this way); correlated rows make the off-diagonal matter."""
    from tqpipe.spectra import log_cross_psd, tdi_asd, tdi_cross_psd

    rng = stream_rng(11, "test", "cross")
    n, fs = 40000, 5.0
    base = rng.standard_normal((2, n))
    x = np.stack([base[0], base[0] + 0.1 * base[1], np.cumsum(base[1]) * 1e-2])  # correlated, one red
    w = rng.standard_normal((5, 3))
    for asd, cross in ((log_asd, log_cross_psd), (tdi_asd, tdi_cross_psd)):
        f, s = cross(x, fs, fmin=1e-3)
        f1, a = asd(w @ x, fs, fmin=1e-3)
        np.testing.assert_array_equal(f, f1)
        assert s.dtype == float
        np.testing.assert_allclose(np.einsum("kp,bpq,kq->kb", w, s, w), a**2, rtol=1e-10)
        np.testing.assert_allclose(np.einsum("bpp->pb", s), asd(x, fs, fmin=1e-3)[1] ** 2, rtol=1e-10)
        np.testing.assert_allclose(s, np.swapaxes(s, 1, 2), rtol=0, atol=1e-12 * np.abs(s).max())
        # the diagonal alone misses the correlation: the combination x0 - x1 is far below it
        diag_only = np.einsum("p,bpp->b", np.array([1.0, 1.0, 0.0]), s)
        assert np.all(asd(x[0] - x[1], fs, fmin=1e-3)[1] ** 2 < 0.05 * diag_only)
    with pytest.raises(ValueError, match=r"must be \(p, n\)"):
        log_cross_psd(x[0], fs)


def test_log_bin_averages_give_the_scatter_of_the_log_asd():
    """White noise, 300 realisations: the relative scatter of each log bin's PSD is 1/sqrt(k)
    (k from the window's correlation over overlapping segments and adjacent bins); counting
    every averaged periodogram value as independent would understate it by up to ~2x."""
    from tqpipe.spectra import log_asd, log_bin_averages, log_bins

    rng = np.random.default_rng(3)
    n, fs = 12000, 5.0
    f, k, width = log_bin_averages(n, fs, 1e-3, 2.0)
    psd = np.array([log_asd(rng.standard_normal(n), fs, 1e-3, 2.0)[1] ** 2 for _ in range(300)])
    assert np.array_equal(f, log_asd(np.zeros(n) + 1.0, fs, 1e-3, 2.0)[0])
    ratio = (psd.std(axis=0) / psd.mean(axis=0)) * np.sqrt(k)
    assert np.all(np.abs(ratio - 1) < 0.2), ratio  # 300 draws: ~4 % sampling error per bin
    assert abs(np.median(ratio) - 1) < 0.05
    naive = np.array([np.count_nonzero(sel) * ((n - nseg) // (nseg - nseg // 2) + 1) for _, nseg, sel in
                      log_bins(n, fs, 1e-3, 2.0)])
    assert np.all(naive > k) and np.max(naive / k) > 2
    assert np.allclose(width[:-1], 0.1)


@pytest.mark.parametrize("nseg", [3375, 3376, 52])
def test_segment_transforms_at_chosen_frequencies_match_the_full_fft(nseg):
    """The cross-spectra transform each segment at the few frequencies their bins use: the same
    detrended, windowed values as the full FFT of every segment, for odd and even lengths (an odd
    one's segments overrun the half-blocks by one sample), on a series with a large offset and
    trend that the detrend must take off exactly."""
    from tqpipe.spectra import _segment_dft, _segment_spectra

    rng = stream_rng(12, "test", "segment-dft")
    n, fs = 20011, 5.0
    x = rng.standard_normal((3, n)) + 1e6 + 1e2 * np.arange(n)
    full, norm = _segment_spectra(x, fs, nseg, "nuttall")
    k = np.array([4, 5, 9, nseg // 2 - 1])
    part, norm2 = _segment_dft(x, fs, nseg, k, "nuttall")
    assert norm2 == norm and part.shape == full[..., k].shape
    np.testing.assert_allclose(part, full[..., k], rtol=0, atol=1e-6 * np.abs(full[..., k]).max())


def test_kept_designs_are_scipys_and_no_caller_can_change_them():
    """The filter designs, windows and log-bin tables a job asks for again and again are made once:
    each equals scipy's own, and what one caller does to its copy reaches no later caller."""
    from scipy import signal

    from tqpipe.spectra import butter_sos, log_bins, periodic_window

    fresh = signal.butter(8, [0.1, 1.0], btype="bandpass", fs=5.0, output="sos")
    first = butter_sos(8, (0.1, 1.0), 5.0, "bandpass")
    assert np.array_equal(first, fresh)
    first[:] = 0.0  # a caller's copy, writable (scipy's filters need that)
    assert np.array_equal(butter_sos(8, (0.1, 1.0), 5.0, "bandpass"), fresh)
    assert np.array_equal(butter_sos(20, 1.2, 5.0), signal.butter(20, 1.2, fs=5.0, output="sos"))

    w = periodic_window("nuttall", 256)
    assert np.array_equal(w, signal.get_window("nuttall", 256))
    assert np.array_equal(periodic_window(["kaiser", 30.0], 64), signal.get_window(("kaiser", 30.0), 64))
    with pytest.raises(ValueError):
        w[0] = 1.0  # kept: read-only
    _, _, sel = log_bins(4096, 5.0)[0]
    with pytest.raises(ValueError):
        sel[0] = True
    assert [(c, n, s.tolist()) for c, n, s in log_bins(4096, 5.0)] == [(c, n, s.tolist()) for c, n, s in log_bins(4096, 5.0)]



@pytest.mark.parametrize("rows", [1, 7, 8, 21])
def test_zero_phase_by_blocks_of_rows_has_the_bits_of_one_transform_of_all(rows):
    """zero_phase transforms ROW_BLOCK rows at a time to keep its buffers small: each row's
    result must have the bits of one transform of the whole block (pocketfft's vectorised rows),
    and the detrend of the co-spectra, also by blocks of rows, those of one expression."""
    from scipy import fft as sp_fft
    from scipy import signal

    from tqpipe.spectra import _detrended, _zero_phase_gain, zero_phase

    fs, n, pad = 5.0, 6007, 400
    sos = signal.butter(8, [0.1, 1.0], btype="bandpass", fs=fs, output="sos")
    x = stream_rng(7, "zero_phase_rows").standard_normal((rows, n)).cumsum(axis=1)
    m = sp_fft.next_fast_len(n + 2 * pad, real=True)
    ext = np.zeros((rows, m))
    ext[:, pad:pad + n] = x
    ext[:, :pad] = 2 * x[:, :1] - x[:, pad:0:-1]
    ext[:, pad + n:n + 2 * pad] = 2 * x[:, -1:] - x[:, -2:-pad - 2:-1]
    whole = sp_fft.irfft(sp_fft.rfft(ext, axis=-1) * _zero_phase_gain(sos.tobytes(), fs, m), m, axis=-1)[:, pad:pad + n]
    got = zero_phase(x, fs, sos, pad)
    assert got.shape == (rows, n) and np.array_equal(got, whole)
    assert np.array_equal(zero_phase(x[0], fs, sos, pad), whole[0])
    t = np.arange(n) - (n - 1) / 2
    assert np.array_equal(_detrended(x, t), x - x.mean(axis=1, keepdims=True) - np.outer(x @ t / (t @ t), t))


def test_segment_transforms_of_a_block_of_rows_have_the_bits_of_each_row_alone():
    """_segment_dft works ROW_BLOCK rows at a time: 21 rows together give each row's bits alone."""
    from tqpipe.spectra import _segment_dft

    x = stream_rng(8, "segment_rows").standard_normal((21, 5001)).cumsum(axis=1)
    k = np.array([1, 2, 5])
    for nseg in (16, 250, 2500):
        z, norm = _segment_dft(x, 5.0, nseg, k, "nuttall")
        alone = [_segment_dft(x[i:i + 1], 5.0, nseg, k, "nuttall") for i in range(x.shape[0])]
        assert all(np.array_equal(z[i], a[0][0]) and a[1] == norm for i, a in enumerate(alone))
