"""Band selection: the zero-phase band-pass, its settling-time edge, and the fit window."""

from __future__ import annotations

import logging
from functools import lru_cache

import numpy as np

from ..spectra import butter_sos, fast_length, zero_phase
from .. import gaps

# scipy.signal (~0.8 s to import, with scipy.stats) is imported by the functions that use it:
# the figure, report and Monte Carlo jobs import this module and call none of them

log = logging.getLogger(__name__)


def check_band(band: tuple[float, float], fs: float, name: str = "band") -> tuple[float, float]:
    """Validate a pass band (Hz) against the sampling rate."""
    lo, hi = (float(b) for b in band)
    nyq = fs / 2
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi < nyq):
        raise ValueError(f"{name} = ({lo}, {hi}) Hz must satisfy 0 < low < high < fs/2 = {nyq} Hz")
    return lo, hi


def bandpass(x: np.ndarray, fs: float, band: tuple[float, float], order: int = 8, pad: int | None = None
             ) -> np.ndarray:
    r"""Zero-phase Butterworth band-pass along the last axis: the gain :math:`|H(f)|^2` of a
    forward-backward pass of the order-``order`` filter, applied in the frequency domain.

    The series is extended by ``pad`` samples of odd reflection at both ends (None: the
    filter's settling time :func:`filter_edge` at 1e-6) and transformed once at a fast length
    :math:`\ge n + 2\,\text{pad}`. Away from the ends (beyond the settling time, where every
    caller keeps its samples) this is ``scipy.signal.sosfiltfilt`` to ~1e-9 of the signal
    (``tests/test_band.py``), and 2-3x faster than its recursion on 48 rows.
    """
    lo, hi = check_band(band, fs)
    if pad is None:
        pad = int(np.ceil(filter_edge(float(fs), (lo, hi), int(order), 1e-6) * fs))
    return zero_phase(x, fs, butter_sos(order, (lo, hi), fs, "bandpass"), pad)


@lru_cache(maxsize=64)
def filter_edge(fs: float, band: tuple[float, float], order: int, tolerance: float) -> float:
    """Settling time (s) of :func:`bandpass`: the largest lag at which its (symmetric) impulse
    response exceeds ``tolerance`` times its peak."""
    from scipy import signal
    lo, hi = check_band(band, fs)
    if not 0 < tolerance < 1:
        raise ValueError(f"edge tolerance must be in (0, 1), got {tolerance!r}")
    sos = butter_sos(order, (lo, hi), fs, "bandpass")
    half = int(np.ceil(20.0 / lo * fs))
    while True:
        x = np.zeros(2 * half + 1)
        x[half] = 1.0
        h = signal.sosfilt(sos, signal.sosfilt(sos, x)[::-1])[::-1]
        above = np.flatnonzero(np.abs(h) > tolerance * np.abs(h).max())
        if above[-1] < 2 * half - 1:
            return float(above[-1] - half) / fs
        if half > 2**24:  # ~40 days at 5 Hz: no band-pass of a sane tolerance rings that long
            raise ValueError(f"the band-pass {band} Hz does not settle to {tolerance!r} within {half / fs:g} s")
        half *= 2


def _check_finite(name: str, x: np.ndarray) -> None:
    if not np.all(np.isfinite(x)):
        bad = np.argwhere(~np.isfinite(np.atleast_2d(x)))[0]
        raise ValueError(f"{name} contains NaN or inf (first at index {tuple(int(i) for i in bad)})")


def _fit_window(n: int, p: int, fs: float, band: tuple[float, float], edge: float | None, filter_order: int,
                edge_tolerance: float) -> tuple[int, int]:
    """(cut, stop): the settling-time cut at each end and the end of the fast-length fit window."""
    if edge is None:
        edge = filter_edge(float(fs), band, int(filter_order), float(edge_tolerance))
    cut = int(np.ceil(edge * fs))
    if 2 * cut >= n - p:
        raise ValueError(f"edge = {edge} s leaves too few samples ({n} in all) for {p} parameters")
    # the covariance works on FFTs of the fit window: shorten it by a few samples (~0.1 %) to a
    # length with small prime factors, which is up to ~6x faster to transform
    return cut, cut + fast_length(n - 2 * cut)


def prepare(
    data: np.ndarray,
    regressors: np.ndarray | None,
    fs: float,
    band: tuple[float, float],
    edge: float | None = None,
    filter_order: int = 8,
    edge_tolerance: float = 1e-6,
    valid: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Validated, band-passed and edge-cut ``(y, a)`` as ``fit`` uses them.

    ``edge`` (s) defaults to the band's settling time :func:`filter_edge` at ``edge_tolerance``.
    ``valid`` (n,) bool: the samples that exist; data and regressors are zeroed outside it before
    the band-pass and within ``edge`` of every gap after it (:mod:`tqpipe.gaps`;
    :func:`fit_weights` is that mask on the fit window).

    These are the inputs of :func:`linear_estimate`; instruments (or a simulated regressor-noise
    realisation for the noise Gram matrix) go through the same call, ``prepare(data, z, ...)[1]``;
    ``regressors=None`` cuts a series alone exactly as the data (``a`` is then (0, m)).
    Series already band-passed: :func:`edge_cut`.
    """
    return _prepare(data, regressors, fs, band, edge, filter_order, edge_tolerance, valid, prefiltered=False)


def edge_cut(data: np.ndarray, regressors: np.ndarray | None, fs: float, band: tuple[float, float],
             edge: float | None = None, filter_order: int = 8, edge_tolerance: float = 1e-6
             ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`prepare` of series that are already band-passed: validated and cut to the fit window."""
    return _prepare(data, regressors, fs, band, edge, filter_order, edge_tolerance, None, prefiltered=True)


def _prepare(data, regressors, fs, band, edge, filter_order, edge_tolerance, valid, prefiltered: bool
             ) -> tuple[np.ndarray, np.ndarray]:
    y = np.asarray(data, dtype=float)
    a = np.empty((0, y.shape[-1])) if regressors is None else np.asarray(regressors, dtype=float)
    if y.ndim != 1 or a.ndim != 2 or a.shape[1] != y.shape[0]:
        raise ValueError(f"data must be (n,) and regressors (p, n); got {y.shape} and {a.shape}")
    _check_finite("data", y)
    _check_finite("regressors", a)
    lo, hi = check_band(band, fs)
    cut, stop = _fit_window(y.size, a.shape[0], fs, (lo, hi), edge, filter_order, edge_tolerance)
    keep = None
    if valid is not None:
        valid = _checked_valid(valid, y.size)
        keep = gaps.eroded(valid, cut).astype(float)
        y, a = y * valid, a * valid
    if not prefiltered:
        y = bandpass(y, fs, (lo, hi), filter_order, pad=cut)
        a = bandpass(a, fs, (lo, hi), filter_order, pad=cut) if a.shape[0] else a
    if keep is not None:
        y, a = y * keep, a * keep
    return y[cut: stop], a[:, cut: stop]


def _checked_valid(valid: np.ndarray, n: int) -> np.ndarray:
    valid = np.asarray(valid)
    if valid.shape != (n,) or valid.dtype != bool:
        raise ValueError(f"valid must be a boolean mask of the {n} samples, got {valid.dtype} {valid.shape}")
    return valid


def fit_weights(valid: np.ndarray, fs: float, band: tuple[float, float], edge: float | None = None,
                filter_order: int = 8, edge_tolerance: float = 1e-6, n_parameters: int = 0) -> np.ndarray:
    """The 0/1 weights :func:`prepare` leaves on its fit window for the mask ``valid``."""
    valid = np.asarray(valid)
    cut, stop = _fit_window(valid.size, n_parameters, fs, check_band(band, fs), edge, filter_order, edge_tolerance)
    return gaps.eroded(_checked_valid(valid, valid.size), cut).astype(float)[cut: stop]
