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

from functools import lru_cache

import numpy as np
from scipy import fft as sp_fft

# scipy.signal (~0.8 s to import, with scipy.stats) is imported by the functions that use it:
# the figure, report and Monte Carlo jobs import this module and call none of them

#: settings for TDI residuals and other series with a large out-of-band excess (e.g. the
#: interpolation error near Nyquist): a Kaiser window (β = 30, sidelobes far below −200 dB)
#: whose wide main lobe needs a larger guard from DC.
HIGH_DYNAMIC_RANGE: dict = {"window": ("kaiser", 30.0), "guard": 12.0}

#: rows :func:`zero_phase`, :func:`log_cross_psd`'s detrend and :func:`_segment_dft` work on at a
#: time: their buffers are those of this many rows, not of the whole block. Each row's numbers do
#: not depend on the rows beside it (pocketfft and the matrix products go row by row): the same bits
ROW_BLOCK = 8


def _row_blocks(rows: int) -> list[slice]:
    """The slices of :data:`ROW_BLOCK` rows that cover ``rows`` rows."""
    return [slice(r0, r0 + ROW_BLOCK) for r0 in range(0, rows, ROW_BLOCK)]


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


def periodic_window(spec: str | tuple | list, n: int) -> np.ndarray:
    """``scipy.signal.get_window(spec, n)`` (periodic), read-only and kept: the Welch and
    cross-spectral estimates ask for the same few windows hundreds of times per job."""
    return _window(tuple(spec) if isinstance(spec, list) else spec, int(n))


@lru_cache(maxsize=64)
def _window(spec: str | tuple, n: int) -> np.ndarray:
    from scipy import signal
    w = signal.get_window(spec, n)
    w.flags.writeable = False
    return w


def butter_sos(order: int, cutoff: float | tuple[float, float], fs: float, btype: str = "lowpass") -> np.ndarray:
    """``scipy.signal.butter(order, cutoff, btype, fs=fs, output="sos")``, designed once: the
    band-passes and low-passes of one job use a handful of designs, each asked for by every
    call (designing one costs ~5 ms, hundreds of times per job). A copy (scipy's filters take
    writable sections)."""
    return _butter(int(order), cutoff, float(fs), btype).copy()


@lru_cache(maxsize=64)
def _butter(order: int, cutoff: float | tuple[float, float], fs: float, btype: str) -> np.ndarray:
    from scipy import signal
    return signal.butter(order, cutoff, btype=btype, fs=fs, output="sos")


def log_bins(n: int, fs: float, fmin: float | None = None, fmax: float | None = None, bins_per_decade: int = 10,
             min_bins: int = 2, guard: float = 4.0) -> list[tuple[float, int, np.ndarray]]:
    """The bins of :func:`log_asd` for ``n`` samples: ``(centre, nseg, selection)`` per resolved
    log bin, ``selection`` the mask of the Welch frequencies of segment length ``nseg`` it averages."""
    return [(c, nseg, sel) for _, _, c, nseg, sel in _log_bin_table(n, fs, fmin, fmax, bins_per_decade, min_bins,
                                                                      guard)]


@lru_cache(maxsize=64)
def _log_bin_table(n: int, fs: float, fmin: float | None, fmax: float | None, bins_per_decade: int,
                   min_bins: int, guard: float) -> tuple[tuple[float, float, float, int, np.ndarray], ...]:
    """:func:`log_bins` with each bin's edges: ``(low, high, centre, nseg, selection)``, kept
    for the job (the selections read-only): every ASD of a series length asks for the same table."""
    if fs <= 0:
        raise ValueError(f"log_asd: fs must be positive, got {fs}")
    nyq = fs / 2
    fmax = nyq if fmax is None else min(fmax, nyq)
    # segment lengths with small prime factors: FFT cost
    nseg_max = fast_length(n // 2) if n >= 64 else n
    fmin = (guard * fs / nseg_max) if fmin is None else fmin
    edges = 10.0 ** np.arange(np.log10(fmin), np.log10(fmax) + 1e-9, 1.0 / bins_per_decade)
    if edges[-1] < fmax:
        edges = np.append(edges, fmax)
    # Welch segment lengths from long to short (50 % overlap)
    lengths = []
    nseg = nseg_max
    while nseg >= 16:
        lengths.append(nseg)
        nseg = fast_length(nseg // 4) if nseg // 4 >= 16 else nseg // 4
    freqs = {nseg: sp_fft.rfftfreq(nseg, 1 / fs) for nseg in lengths}
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        for nseg in reversed(lengths):  # shortest segments first
            f = freqs[nseg]
            sel = (f >= lo) & (f < hi) & (f > 0)
            if np.count_nonzero(sel) >= min_bins and lo >= guard * fs / nseg:
                sel.flags.writeable = False
                out.append((float(lo), float(hi), float(np.sqrt(lo * hi)), nseg, sel))
                break
        # a bin no length resolves is dropped: not resolvable without leakage from lower frequencies
    if not out:
        raise ValueError("log_asd: no frequency bin between fmin and fmax is resolved by the data")
    return tuple(out)


def _checked(x: np.ndarray, fs: float, name: str) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim == 0 or x.shape[-1] < 16:
        raise ValueError(f"{name} needs at least 16 samples along the last axis, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name}: input contains NaN or inf")
    if fs <= 0:
        raise ValueError(f"{name}: fs must be positive, got {fs}")
    return x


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
    x = _checked(x, fs, "log_asd")
    bins = log_bins(x.shape[-1], fs, fmin, fmax, bins_per_decade, min_bins, guard)
    psd = {nseg: welch(x, fs, nseg, window)[1] for nseg in sorted({b[1] for b in bins}, reverse=True)}
    values = [psd[nseg][..., sel].mean(axis=-1) for _, nseg, sel in bins]
    return np.array([b[0] for b in bins]), np.sqrt(np.stack(values, axis=-1))


def log_cross_psd(x: np.ndarray, fs: float, fmin: float | None = None, fmax: float | None = None,
                  bins_per_decade: int = 10, window: str | tuple = "nuttall") -> tuple[np.ndarray, np.ndarray]:
    r"""Co-spectral matrices (the real part of the cross-spectral matrices) of the rows of ``x``
    (p, n) on the bins of :func:`log_asd`, (bins, p, p), real and symmetric.

    The same segments, detrending, window and bin averages: for real weights w,
    :math:`w^\top S w` is the PSD :func:`log_asd` gives for :math:`w\cdot x` (the squared ASD;
    the quadrature part cancels in it), so the summed PSD of many combinations
    :math:`\sum_k \mathrm{PSD}(w_k\cdot x) = \mathrm{tr}(C S)` with :math:`C = \sum_k w_k w_k^\top`
    costs one pass over the p rows.

    Each bin uses a few Welch frequencies of its segment length N (2-6 of N/2), so the
    segments are transformed at those frequencies only (:func:`_segment_dft`), not by a full FFT.
    """
    x = _checked(x, fs, "log_cross_psd")
    if x.ndim != 2:
        raise ValueError(f"log_cross_psd: x must be (p, n), got shape {x.shape}")
    p, n = x.shape
    bins = log_bins(n, fs, fmin, fmax, bins_per_decade)
    # a linear fit over the whole record: every segment's own detrend removes it again, and
    # without it the transforms would sum large offsets that the detrend then cancels
    t = np.arange(n) - (n - 1) / 2
    x = _detrended(x, t)
    out = np.empty((len(bins), p, p))
    for nseg in sorted({b[1] for b in bins}, reverse=True):
        mine = [j for j, b in enumerate(bins) if b[1] == nseg]
        used = np.flatnonzero(np.any([bins[j][2] for j in mine], axis=0))
        z, norm = _segment_dft(x, fs, nseg, used, window)
        one_sided = _one_sided(nseg)  # these count twice (never DC; Nyquist once)
        weight = np.sqrt(np.where((used >= one_sided.start) & (used < one_sided.stop), 2.0, 1.0) / norm)
        z *= weight
        for j in mine:
            parts = z[..., np.searchsorted(used, np.flatnonzero(bins[j][2]))]  # (p, segments, m)
            flat = np.concatenate([parts.real, parts.imag], axis=1).reshape(p, -1)
            out[j] = (flat @ flat.T) / (parts.shape[1] * parts.shape[2])
    return np.array([b[0] for b in bins]), out


def _detrended(x: np.ndarray, t: np.ndarray) -> np.ndarray:
    """x minus each row's mean and least-squares slope over t, written row block by row block
    (no whole-size temporaries; each element as ``x - mean - slope * t``)."""
    mean, slope = x.mean(axis=1, keepdims=True), (x @ t / (t @ t))[:, None]
    out = np.empty(x.shape)
    for r in _row_blocks(x.shape[0]):
        out[r] = x[r] - mean[r] - slope[r] * t
    return out


def _segment_dft(x: np.ndarray, fs: float, nseg: int, k: np.ndarray, window: str | tuple
                 ) -> tuple[np.ndarray, float]:
    r"""The transforms of :func:`_segment_spectra` at the frequency indices ``k`` only: (p,
    segments, len(k)) complex, and the same normalisation.

    One matrix product per half-segment block: with step :math:`h = N - \lfloor N/2 \rfloor`,
    segment j is block j (h samples) followed by the first N - h samples of block j + 1, so
    :math:`x_j\cdot M = B_j M_{:h} + B_{j+1, :N-h} M_{h:}` with M the windowed cosines and
    sines at ``k`` and the mean and slope projections of the detrend. The detrend then comes
    off the transform: :math:`\sum_u (x_u - \mu - \beta t_u) w_u e^{-i\omega u} = X -
    \mu W_0 - \beta W_t`."""
    p, n = x.shape
    step = nseg - nseg // 2
    segments = (n - nseg) // step + 1
    u = np.arange(nseg)
    t = u - (nseg - 1) / 2
    w = periodic_window(window, nseg)
    phase = 2 * np.pi * np.outer(u, k) / nseg
    m = k.size
    basis = np.concatenate([w[:, None] * np.cos(phase), -w[:, None] * np.sin(phase),
                            np.full((nseg, 1), 1.0 / nseg), (t / (t @ t))[:, None]], axis=1)
    blocks = (segments + 1) * step
    w0 = basis[:, :m].sum(axis=0) + 1j * basis[:, m:2 * m].sum(axis=0)
    wt = t @ basis[:, :m] + 1j * (t @ basis[:, m:2 * m])
    out = np.empty((p, segments, m), dtype=complex)
    for r in _row_blocks(p):  # a few rows at a time: the short segments' products are large
        rows = x[r]
        if blocks > n:  # at most one sample past the end, which no segment uses
            rows = np.concatenate([rows, np.zeros((rows.shape[0], blocks - n))], axis=1)
        b = rows[:, :blocks].reshape(rows.shape[0], segments + 1, step)
        z = b[:, :segments] @ basis[:step] + b[:, 1:, :nseg - step] @ basis[step:]
        mean, slope = z[..., 2 * m: 2 * m + 1], z[..., 2 * m + 1:]
        out[r] = z[..., :m] + 1j * z[..., m:2 * m] - mean * w0 - slope * wt
    return out, fs * (w @ w)


def _segment_spectra(x: np.ndarray, fs: float, nseg: int, window: str | tuple) -> tuple[np.ndarray, float]:
    """FFTs of the detrended, windowed 50 %-overlap segments (..., segments, nseg//2+1), and the
    PSD normalisation fs·Σw² (one-sided: all but DC and an even nseg's Nyquist count twice)."""
    step = nseg - nseg // 2  # noverlap = nseg // 2, as scipy
    segs = np.lib.stride_tricks.sliding_window_view(x, nseg, axis=-1)[..., ::step, :]
    t = np.arange(nseg) - (nseg - 1) / 2
    slope = (segs @ t) / (t @ t)
    w = periodic_window(window, nseg)
    detrended = segs - segs.mean(axis=-1, keepdims=True) - slope[..., None] * t
    return sp_fft.rfft(detrended * w, axis=-1), fs * (w @ w)


def _one_sided(nseg: int) -> slice:
    return slice(1, (nseg + 1) // 2)


def welch(x: np.ndarray, fs: float, nseg: int, window: str | tuple = "nuttall") -> tuple[np.ndarray, np.ndarray]:
    """One-sided Welch PSD along the last axis: 50 % overlap, linear detrend per segment.

    Same estimate as ``scipy.signal.welch(..., detrend="linear")``, vectorised over the
    segments: scipy detrends each segment in its own call, which dominated the pipeline's
    cost for short segments (hundreds of thousands of calls per ASD).
    """
    spectra, norm = _segment_spectra(x, fs, nseg, window)
    p = (np.abs(spectra) ** 2).mean(axis=-2) / norm
    p[..., _one_sided(nseg)] *= 2
    return sp_fft.rfftfreq(nseg, 1 / fs), p


def log_bin_averages(n: int, fs: float, fmin: float | None = None, fmax: float | None = None,
                     bins_per_decade: int = 10, min_bins: int = 2, window: str | tuple = "nuttall",
                     guard: float = 4.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""How many independent periodogram values each bin of :func:`log_asd` averages, for ``n`` samples.

    Returns ``(f, k, width)``: the bin centres (as :func:`log_asd`), the equivalent number k of
    independent averages, and the bin's width in decades. A bin averages m adjacent Welch
    frequencies of S segments (50 % overlap). For noise with a locally flat spectrum the
    periodogram values of segments offset by s samples at frequencies d bins apart correlate as
    :math:`\rho(s, d) = |\sum_u w_u w_{u+s} e^{-2\pi i d u/N}|^2 / (\sum_u w_u^2)^2` (window w,
    segment length N), so :math:`k = (S m)^2 / \sum_{a,b,i,j} \rho((a-b)N/2, i-j)`; the PSD
    estimate scatters as :math:`\chi^2_{2k}/2k`, relative standard deviation :math:`1/\sqrt k`
    (its ASD :math:`\approx 1/(2\sqrt k)`). The per-segment linear detrend is neglected (it
    removes two of N degrees of freedom, all at the lowest frequencies).
    """
    if n < 16:
        raise ValueError(f"log_bin_averages needs at least 16 samples, got {n}")
    table = _log_bin_table(n, fs, fmin, fmax, bins_per_decade, min_bins, guard)
    rho: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    k = np.empty(len(table))
    for b, (_, _, _, nseg, sel) in enumerate(table):
        step = nseg - nseg // 2
        if nseg not in rho:
            w = periodic_window(window, nseg)
            norm = (w @ w) ** 2
            rho[nseg] = tuple(np.abs(sp_fft.fft(w[: nseg - s] * w[s:], nseg)) ** 2 / norm for s in (0, step))
        same, next_ = rho[nseg]
        m, segments = int(np.count_nonzero(sel)), (n - nseg) // step + 1
        d = np.arange(-(m - 1), m)
        pairs = (m - np.abs(d)) * (segments * same[np.abs(d)] + 2 * (segments - 1) * next_[np.abs(d)])
        k[b] = (segments * m) ** 2 / pairs.sum()
    f = np.array([t[2] for t in table])
    width = np.array([np.log10(t[1] / t[0]) for t in table])
    return f, k, width


def _tdi_crop(n: int, fs: float, lowpass: float) -> int:
    """Samples :func:`tdi_asd` drops at each end after its low-pass (none for a short series)."""
    crop = int(400 * fs / lowpass)
    return crop if n > 4 * crop else 0


def zero_phase(x: np.ndarray, fs: float, sos: np.ndarray, pad: int) -> np.ndarray:
    r"""Zero-phase filtering along the last axis: the gain :math:`|H(f)|^2` of a forward-backward
    pass of the second-order sections ``sos``, applied to one FFT of the series extended by
    ``pad`` samples of odd reflection at both ends (at a fast length). Beyond the filter's
    settling time from the ends it equals ``scipy.signal.sosfiltfilt`` to rounding
    (``tests/test_band.py``), at a fraction of the recursion's cost on many rows. The rows are
    transformed :data:`ROW_BLOCK` at a time straight into the result."""
    x = np.asarray(x, dtype=float)
    n = x.shape[-1]
    pad = max(0, min(int(pad), n - 1))
    m = sp_fft.next_fast_len(n + 2 * pad, real=True)
    gain = _zero_phase_gain(np.asarray(sos, dtype=float).tobytes(), float(fs), m)
    rows = x.reshape(-1, n)
    out = np.empty(rows.shape)
    for r in _row_blocks(rows.shape[0]):
        block = rows[r]
        # the extended series written once into the zero-filled buffer the transform reads (a
        # concatenation padded again by the FFT copied every row twice)
        ext = np.zeros((block.shape[0], m))
        ext[:, pad:pad + n] = block
        if pad:
            ext[:, :pad] = 2 * block[:, :1] - block[:, pad:0:-1]
            ext[:, pad + n:n + 2 * pad] = 2 * block[:, -1:] - block[:, -2:-pad - 2:-1]
        spectrum = sp_fft.rfft(ext, axis=-1)
        del ext
        spectrum *= gain
        out[r] = sp_fft.irfft(spectrum, m, axis=-1, overwrite_x=True)[:, pad:pad + n]
    return out.reshape(x.shape)


@lru_cache(maxsize=16)
def _zero_phase_gain(sos_bytes: bytes, fs: float, m: int) -> np.ndarray:
    """:math:`|H|^2` of the sections (as bytes, hashable) on the rfft bins of ``m`` samples."""
    from scipy import signal
    sos = np.frombuffer(sos_bytes).reshape(-1, 6)
    _, h = signal.sosfreqz(sos, worN=sp_fft.rfftfreq(m, 1.0 / fs), fs=fs)
    return np.abs(h) ** 2


def _tdi_lowpassed(x: np.ndarray, fs: float, lowpass: float, name: str) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if not 0 < lowpass < fs / 2:
        raise ValueError(f"{name}: lowpass must be in (0, fs/2), got {lowpass}")
    sos = butter_sos(20, lowpass, fs)
    crop = _tdi_crop(x.shape[-1], fs, lowpass)
    # the reflection covers the crop (the order-20 low-pass settles within ~100 samples), or
    # sosfiltfilt's own default length for a series too short to crop
    y = zero_phase(x, fs, sos, crop or 3 * (2 * len(sos) + 1))
    return y[..., crop: y.shape[-1] - crop]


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
    y = _tdi_lowpassed(x, fs, lowpass, "tdi_asd")
    return log_asd(y, fs, fmin=fmin, fmax=min(fmax, lowpass), bins_per_decade=bins_per_decade)


def tdi_model_asd(psd, n: int, fs: float, fmin: float | None = None, fmax: float = 1.0, lowpass: float = 1.2,
                  bins_per_decade: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """What :func:`tdi_asd` gives on average for a series of ``n`` samples whose PSD is the
    model ``psd(f)`` (m²/Hz): the same bins, each the mean of the model over the Fourier
    frequencies the bin averages, times the zero-phase low-pass's power response. No random
    numbers; window leakage, negligible for the smooth curves it is used for, is left out."""
    from scipy import signal
    if not 0 < lowpass < fs / 2:
        raise ValueError(f"tdi_model_asd: lowpass must be in (0, fs/2), got {lowpass}")
    m = n - 2 * _tdi_crop(n, fs, lowpass)  # the length _tdi_lowpassed leaves
    sos = butter_sos(20, lowpass, fs)
    centres, values = [], []
    for centre, nseg, sel in log_bins(m, fs, fmin, min(fmax, lowpass), bins_per_decade):
        f = sp_fft.rfftfreq(nseg, 1 / fs)[sel]
        gain = np.abs(signal.sosfreqz(sos, worN=f, fs=fs)[1]) ** 4  # filtfilt: |H|^2 in amplitude
        centres.append(centre)
        values.append(np.mean(np.asarray(psd(f), dtype=float) * gain))
    return np.array(centres), np.sqrt(np.array(values))


def tdi_asd_averages(n: int, fs: float, fmin: float | None = None, fmax: float = 1.0, lowpass: float = 1.2,
                     bins_per_decade: int = 10) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`log_bin_averages` of :func:`tdi_asd` on ``n`` samples (after its edge crop)."""
    return log_bin_averages(n - 2 * _tdi_crop(n, fs, lowpass), fs, fmin=fmin, fmax=min(fmax, lowpass),
                            bins_per_decade=bins_per_decade)


def tdi_cross_psd(x: np.ndarray, fs: float, fmin: float | None = None, fmax: float = 1.0, lowpass: float = 1.2,
                  bins_per_decade: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """:func:`log_cross_psd` of TDI outputs (p, n) after :func:`tdi_asd`'s low-pass: its
    ``w^T S w`` is ``tdi_asd(w·x)**2`` for real w."""
    y = _tdi_lowpassed(x, fs, lowpass, "tdi_cross_psd")
    return log_cross_psd(y, fs, fmin=fmin, fmax=min(fmax, lowpass), bins_per_decade=bins_per_decade)


def band_mask(f: np.ndarray, band: tuple[float, float]) -> np.ndarray:
    """Boolean mask of ``f`` inside the closed interval ``band``."""
    lo, hi = band
    return (f >= lo) & (f <= hi)
