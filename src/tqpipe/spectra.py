"""Spectral estimates: one-sided amplitude spectral densities on a log-frequency grid.

A plain Welch estimate with one segment length is either too coarse at 1e-4 Hz or too noisy
at 1 Hz. :func:`log_asd` combines several Welch estimates (segment lengths N/2, N/8, …)
and, for every log-spaced frequency bin, averages the PSD of the *shortest* segment length
whose resolution still puts at least ``min_bins`` Welch frequencies in that bin *and* keeps
the bin ``guard`` resolution steps away from DC — the same idea as LPSD (Tröbs & Heinzel
2006) at a fraction of the cost. Low bins then use long segments (resolution), high bins
short ones (many averages).

TDI residuals span many decades of dynamic range, so spectral leakage matters: the default
window is the 4-term Nuttall window (sidelobes −93 dB) and each segment is linearly
detrended.
"""

from __future__ import annotations

import numpy as np
from scipy import fft as sp_fft
from scipy import signal

#: settings for TDI residuals and other series with a large out-of-band excess (e.g. the
#: interpolation error near Nyquist): a Kaiser window (β = 30, sidelobes far below −200 dB)
#: whose wide main lobe needs a larger guard from DC.
HIGH_DYNAMIC_RANGE: dict = {"window": ("kaiser", 30.0), "guard": 12.0}


def fast_length(n: int, max_prime: int = 13) -> int:
    """Largest m <= n whose prime factors are all <= ``max_prime``: pocketfft transforms such
    lengths several times faster than lengths with a large prime factor (measured 0.3 s
    against 1.9 s for 48 rows of ~4.3e5 samples), and they lie within ~0.1 % of n."""
    if n < 1:
        raise ValueError(f"fast_length: n must be positive, got {n}")
    primes = [p for p in (2, 3, 5, 7, 11, 13) if p <= max_prime]
    for m in range(n, 0, -1):
        r = m
        for p in primes:
            while r % p == 0:
                r //= p
        if r == 1:
            return m
    return 1


def log_asd(
    x: np.ndarray,
    fs: float,
    fmin: float | None = None,
    fmax: float | None = None,
    bins_per_decade: int = 10,
    min_bins: int = 2,
    window: str | tuple = "nuttall",
    guard: float = 4.0,
) -> tuple[np.ndarray, np.ndarray]:
    """One-sided ASD of ``x`` (last axis is time) on log-spaced bins.

    Returns ``(f, asd)`` with ``f`` the geometric bin centres and ``asd`` shaped
    ``x.shape[:-1] + (len(f),)``, in units of ``x``/Hz^1/2. Bins that no segment length
    resolves (fewer than ``min_bins`` frequencies, or closer to DC than ``guard``
    resolution steps of the longest segment, N/2) are dropped.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim == 0 or x.shape[-1] < 16:
        raise ValueError(f"log_asd needs at least 16 samples along the last axis, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("log_asd: input contains NaN or inf")
    if fs <= 0:
        raise ValueError(f"log_asd: fs must be positive, got {fs}")
    n = x.shape[-1]
    nyq = fs / 2
    fmax = nyq if fmax is None else min(fmax, nyq)
    # segment lengths with small prime factors: FFT cost
    nseg_max = fast_length(n // 2) if n >= 64 else n
    fmin = (guard * fs / nseg_max) if fmin is None else fmin
    edges = 10.0 ** np.arange(np.log10(fmin), np.log10(fmax) + 1e-9, 1.0 / bins_per_decade)
    if edges[-1] < fmax:
        edges = np.append(edges, fmax)

    # Welch estimates from long to short segments (50 % overlap).
    estimates = []
    nseg = nseg_max
    while nseg >= 16:
        f, p = welch(x, fs, nseg, window)
        estimates.append((nseg, f, p))
        nseg = fast_length(nseg // 4) if nseg // 4 >= 16 else nseg // 4

    centres, values = [], []
    for lo, hi in zip(edges[:-1], edges[1:]):
        chosen = None
        for nseg, f, p in reversed(estimates):  # shortest segments first
            sel = (f >= lo) & (f < hi) & (f > 0)
            if np.count_nonzero(sel) >= min_bins and lo >= guard * fs / nseg:
                chosen = p[..., sel].mean(axis=-1)
                break
        if chosen is None:
            continue  # not resolvable without leakage from lower frequencies
        centres.append(np.sqrt(lo * hi))
        values.append(chosen)
    if not centres:
        raise ValueError("log_asd: no frequency bin between fmin and fmax is resolved by the data")
    return np.asarray(centres), np.sqrt(np.stack(values, axis=-1))


def welch(x: np.ndarray, fs: float, nseg: int, window: str | tuple = "nuttall") -> tuple[np.ndarray, np.ndarray]:
    """One-sided Welch PSD along the last axis: 50 % overlap, linear detrend per segment.

    Same estimate as ``scipy.signal.welch(..., detrend="linear")``, vectorised over the
    segments: scipy detrends each segment in its own call, which dominated the pipeline's
    cost for short segments (hundreds of thousands of calls per ASD).
    """
    step = nseg - nseg // 2  # noverlap = nseg // 2, as scipy
    segs = np.lib.stride_tricks.sliding_window_view(x, nseg, axis=-1)[..., ::step, :]
    t = np.arange(nseg) - (nseg - 1) / 2
    slope = (segs @ t) / (t @ t)
    w = signal.get_window(window, nseg)
    detrended = segs - segs.mean(axis=-1, keepdims=True) - slope[..., None] * t
    power = np.abs(sp_fft.rfft(detrended * w, axis=-1)) ** 2
    p = power.mean(axis=-2) / (fs * (w @ w))
    p[..., 1:(nseg + 1) // 2] *= 2  # one-sided: double all but DC and (even nseg) Nyquist
    return sp_fft.rfftfreq(nseg, 1 / fs), p


def tdi_asd(
    x: np.ndarray,
    fs: float,
    fmin: float | None = None,
    fmax: float = 1.0,
    lowpass: float = 1.2,
    bins_per_decade: int = 10,
) -> tuple[np.ndarray, np.ndarray]:
    """Leakage-safe ASD of TDI outputs on log bins up to ``fmax``.

    TDI series carry interpolation error that grows steeply toward Nyquist, far above the
    in-band level; a zero-phase 20th-order Butterworth low-pass at ``lowpass`` Hz removes it
    (edges cropped by 4/lowpass·100 samples) before :func:`log_asd` with the Nuttall window.
    """
    x = np.asarray(x, dtype=float)
    if not 0 < lowpass < fs / 2:
        raise ValueError(f"tdi_asd: lowpass must be in (0, fs/2), got {lowpass}")
    sos = signal.butter(20, lowpass, fs=fs, output="sos")
    crop = int(400 * fs / lowpass)
    y = signal.sosfiltfilt(sos, x, axis=-1)
    if y.shape[-1] > 4 * crop:
        y = y[..., crop:-crop]
    return log_asd(y, fs, fmin=fmin, fmax=min(fmax, lowpass), bins_per_decade=bins_per_decade)


def band_mask(f: np.ndarray, band: tuple[float, float]) -> np.ndarray:
    """Boolean mask of ``f`` inside the closed interval ``band``."""
    lo, hi = band
    return (f >= lo) & (f <= hi)
