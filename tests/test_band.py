"""The frequency-domain zero-phase band-pass against scipy's forward-backward recursion."""

import numpy as np
import pytest
from scipy import signal

from tqpipe import estimation

FS = 5.0


@pytest.mark.parametrize("band", [(0.1, 1.0), (0.01, 0.1)])
def test_bandpass_matches_sosfiltfilt_beyond_the_settling_time(band):
    rng = np.random.default_rng(7)
    n = 60_000
    x = np.cumsum(rng.standard_normal((3, n)), axis=1)  # red, like the regressors' drift terms
    cut = int(np.ceil(estimation.filter_edge(FS, band, 8, 1e-6) * FS))
    sos = signal.butter(8, band, btype="bandpass", fs=FS, output="sos")
    ref = signal.sosfiltfilt(sos, x, axis=-1, padtype="odd", padlen=cut)
    got = estimation.bandpass(x, FS, band, 8, pad=cut)
    inner = slice(cut, n - cut)
    scale = np.abs(ref[:, inner]).max()
    assert got.shape == x.shape
    assert np.abs(got[:, inner] - ref[:, inner]).max() < 1e-8 * scale


def test_bandpass_is_row_independent_and_deterministic():
    rng = np.random.default_rng(3)
    x = rng.standard_normal((5, 20_000))
    both = estimation.bandpass(x, FS, (0.1, 1.0))
    assert np.array_equal(both[2], estimation.bandpass(x[2], FS, (0.1, 1.0)))
    assert np.array_equal(both, estimation.bandpass(x, FS, (0.1, 1.0)))


def test_bandpass_rejects_a_band_beyond_nyquist():
    with pytest.raises(ValueError, match="fs/2"):
        estimation.bandpass(np.zeros(100), FS, (0.1, 3.0))


def test_fd_band_follows_the_duration_and_refuses_a_record_too_short():
    # a day: the configured band; two hours: the lower edge at 10 cycles of the record
    assert estimation.fit_band([1e-3, 1.0], 10, 86400.0, FS) == (1e-3, 1.0)
    assert estimation.fit_band([1e-3, 1.0], 10, 7200.0, FS) == (10 / 7200.0, 1.0)
    with pytest.raises(ValueError, match="estimation.fd.min_cycles = 10 cycles below the upper edge 0.002 Hz"):
        estimation.fit_band([1e-3, 2e-3], 10, 3600.0, FS)
    with pytest.raises(ValueError, match="fs/2"):
        estimation.fit_band([1e-3, 3.0], 10, 3600.0, FS)


def test_tdi_lowpass_matches_sosfiltfilt_inside_the_crop():
    from tqpipe import spectra

    rng = np.random.default_rng(11)
    x = np.cumsum(rng.standard_normal((2, 40_000)), axis=1)
    sos = signal.butter(20, 1.2, fs=FS, output="sos")
    crop = spectra._tdi_crop(x.shape[-1], FS, 1.2)
    ref = signal.sosfiltfilt(sos, x, axis=-1)[:, crop:-crop]
    got = spectra._tdi_lowpassed(x, FS, 1.2, "test")
    assert crop > 0 and got.shape == ref.shape
    assert np.abs(got - ref).max() < 1e-9 * np.abs(ref).max()
