r"""Frequency-domain generalized least squares (Whittle likelihood) of the TTL parameters, jointly over channels.

Model, per channel c = 1..C (e.g. the three rotations of a null channel):
:math:`y_c(t) = \sum_p \theta_p\, r_{cp}(t) + n_c(t)`, with n stationary Gaussian coloured noise,
possibly correlated between channels, and regressors measured with sensing noise
(:math:`a = a_\mathrm{true} + e`).

Procedure (:func:`fd_estimate`):

1. **taper** data and regressors with the same window :math:`w_t` (``FdOptions.window``). The
   model is linear, so :math:`w y = \sum_p \theta_p\, w r_p + w n` holds exactly: the taper
   changes the weighting, never the expectation (no band-pass, no edge cut, no filter ringing);
   it only keeps the leakage of the strong red content below the band out of the band's bins;
2. **rFFT** and keep the bins k with :math:`f_k` in ``FdOptions.band``:
   :math:`Y_k` (C,), :math:`A_k` (C, p);
3. **Whittle likelihood**: the positive-frequency bins are independent circular complex
   Gaussians, :math:`Y_k \sim \mathcal{CN}(A_k\theta, S_k)` with the C×C cross-spectral matrix
   :math:`S_k = E[N_k N_k^H]` of the tapered noise (unnormalised DFT power), so
   :math:`-\ln L = \sum_k (Y_k - A_k\theta)^H S_k^{-1} (Y_k - A_k\theta) + \mathrm{const}`.
   θ is real; the maximum is the GLS

   .. math:: \hat\theta = N^{-1} b,\quad N = 2\sum_k \mathrm{Re}(A_k^H S_k^{-1} A_k),\quad
             b = 2\sum_k \mathrm{Re}(A_k^H S_k^{-1} Y_k)

   (real parts: a bin and its negative-frequency mirror contribute complex conjugates).
   N is the Fisher matrix of the same likelihood; C = 1 weights each bin by 1/PSD;
4. **noise spectrum by iteration**: start with :math:`S_k = I` (unweighted frequency-domain
   least squares over the band), then ``iterations`` times: residual spectra
   :math:`R_k = Y_k - A_k\hat\theta`, :math:`\hat S_k` = boxcar average of :math:`R_k R_k^H` over
   ``smooth_bins`` neighbouring bins of the band **leaving bin k itself out** (normalised by
   the number of bins inside the band at its edges), refit. Leaving the own bin out keeps a
   bin's weight independent of its own noise: with it in, bins where the regressor noise
   happens to be large are down-weighted by it, and the EIV term G of an independent
   realisation over-corrects (measured +4.5 % at noise-to-signal ~0.3, +2.8 % without). The last fit uses the spectrum of the residual of the one before;
   that spectrum is the one reported and the one in N. :math:`\hat S_k` is inverted per bin
   as a pseudo-inverse after scaling to unit diagonal (eigenvalues below ``rcond`` of the
   largest dropped: exactly shared noise between channels carries no extra information);
5. **errors in variables** (optional ``regressor_noise``): with measured regressors
   :math:`E[b] = (N - G)\theta` to first order, :math:`G = E[2\sum_k\mathrm{Re}(A_k^H S_k^{-1} E_k)]`.
   G is estimated from an independent simulated realisation: measured regressors
   :math:`\hat A` and their sensing noise :math:`\hat E` of a noise-only simulation, tapered,
   transformed and weighted exactly like the data, :math:`G = 2\sum_k\mathrm{Re}(\hat A_k^H
   S_k^{-1}\hat E_k)` (non-symmetric when a control loop feeds the sensing noise into the true
   angles); :math:`\hat\theta = (N-G)^{-1} b`;
6. **covariance**: ``fisher_covariance`` is :math:`N^{-1}` (Cramér–Rao bound for exactly known
   regressors). ``covariance`` (the reported σ) is :math:`N^{-1}` for plain fd and the sandwich
   :math:`(N-G)^{-1} N (N-G)^{-\top}` for the corrected form (M treated as fixed, like
   ``linear_estimate(..., "corrected")``: somewhat optimistic at large regressor noise). Both
   ignore the taper's loss of effective length, :math:`\kappa = n\sum w^4/(\sum w^2)^2` in
   variance for locally white noise (1.055 for a Tukey window of taper fraction 0.1, 1.94 for
   Hann): choose a window with a short taper.

The regressor rows are scaled to unit norm in the band before any product (constants and
drifts differ by ~1e5 in scale); the condition number reported is the square root of that of
the scaled normal matrix actually inverted (:math:`N` or :math:`N - G`, scaled to unit
diagonal): for N that of the whitened, column-scaled design, comparable with the least-squares
design condition number.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import fft as sp_fft
from scipy import linalg, signal

from ..spectra import fast_length
from .. import gaps
from .band import _check_finite, check_band
from .binwise import weighted_spectra
from .spectral import JOINT_RCOND, CovarianceSigmas, interleaved

log = logging.getLogger(__name__)

Window = str | tuple


@dataclass(frozen=True)
class FdOptions:
    """Settings of :func:`fd_estimate` (the pipeline fills them from ``estimation.fd`` and
    ``estimation.smooth_bins``)."""

    band: tuple[float, float]  # Hz, the bins fitted
    iterations: int  # noise-spectrum re-estimations after the unweighted start (0 = unweighted LS)
    smooth_bins: int  # bins averaged for the residual cross-spectral matrix
    window: Window  # scipy.signal.get_window spec, e.g. ("tukey", 0.1)
    rcond: float = JOINT_RCOND  # per-bin pseudo-inverse cut of the scaled cross-spectral matrix
    #: bands (Hz) inside ``band`` whose Fisher matrix is also returned (the Cramér–Rao bound of
    #: data limited to them, with the noise spectrum of the whole-band fit)
    sub_bands: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class FdEstimate(CovarianceSigmas):
    """Outcome of :func:`fd_estimate`."""

    estimate: np.ndarray  # (p,)
    covariance: np.ndarray  # (p, p), reported: N^-1, or the EIV sandwich
    fisher_covariance: np.ndarray  # (p, p), N^-1
    residual: np.ndarray  # (C, n), y - a^T theta on the untapered series (n after the fast-length cut)
    frequency: np.ndarray  # (m,) Hz, the fitted bins
    noise_spectrum: np.ndarray  # (m, C, C) one-sided cross-PSD (y units² / Hz) used in the last fit
    condition_number: float  # of the whitened column-scaled design: sqrt of that of the scaled normal matrix
    band: tuple[float, float]
    n_bins: int
    iterations: int
    eiv_corrected: bool
    channels: tuple["FdEstimate", ...] = ()  # each channel alone (``each_channel=True``)
    sub_band_fisher: tuple[np.ndarray, ...] = ()  # (p, p) N^-1 of each of ``FdOptions.sub_bands``
    variance_factor: float = 1.0  # κ of the gap mask, in the covariances (1: no gaps)
    #: with ``regressor_noise``: how N depends on the sensing noise (:func:`sensing_normals`), for
    #: the whole band and each sub-band; None without
    sensing_normal: tuple[np.ndarray, np.ndarray] | None = None
    sub_band_sensing_normal: tuple[tuple[np.ndarray, np.ndarray], ...] = ()

    @property
    def n_samples(self) -> int:
        return int(self.residual.shape[1])


@dataclass(frozen=True)
class _Spectra:
    """Tapered in-band spectra of one problem, regressors scaled to unit norm; C-contiguous, the
    bins innermost (the products' interleaved operands, :func:`_weighted_products`)."""

    y: np.ndarray  # (C, m)
    a: np.ndarray  # (C, p, m), scaled
    scale: np.ndarray  # (p,)
    sim_a: np.ndarray | None  # (C, p, m), scaled like a
    sim_e: np.ndarray | None
    frequency: np.ndarray
    window_power: float  # sum of w^2
    #: the gap mask's share of κ (:func:`tqpipe.gaps.variance_factor`), applied to the covariances
    kappa: float = 1.0


def fit_band(band: Sequence[float], min_cycles: float, duration: float, fs: float,
             name: str = "estimation.fd.band") -> tuple[float, float]:
    """The bins fd fits: ``band`` (Hz) with its lower edge raised to ``min_cycles / duration``.

    The lowest bins of a short record hold few cycles of the signal and are the most leaked by
    the taper, so the lower edge follows the data length; a record too short to hold
    ``min_cycles`` cycles below the upper edge is refused, naming the keys to change.
    """
    lo, hi = check_band(band, fs, name=name)
    if not (np.isfinite(duration) and duration > 0 and min_cycles > 0):
        raise ValueError(f"{name}: duration {duration!r} s and estimation.fd.min_cycles {min_cycles!r} must be positive")
    low = max(lo, float(min_cycles) / float(duration))
    if low >= hi:
        raise ValueError(f"{name}: {duration:g} s of data hold fewer than estimation.fd.min_cycles = {min_cycles:g} "
                         f"cycles below the upper edge {hi:g} Hz (the lower edge would be {low:g} Hz); "
                         "lengthen duration, lower estimation.fd.min_cycles or leave fd out of estimation.estimators")
    return low, hi


def _channels(x: np.ndarray | Sequence[np.ndarray], name: str, ndim: int) -> list[np.ndarray]:
    """Per-channel float arrays of ``ndim`` dimensions each, checked finite (no stacking copy)."""
    if isinstance(x, np.ndarray) and x.ndim == ndim + 1:
        items = list(x)
    elif isinstance(x, (list, tuple)) and x and not isinstance(x, np.ndarray):
        items = [np.asarray(v, dtype=float) for v in x]
    else:
        shape = np.shape(x) if isinstance(x, np.ndarray) else type(x).__name__
        raise ValueError(f"{name} must be {'(C, n)' if ndim == 1 else '(C, p, n)'} (or a list of C "
                         f"{'(n,)' if ndim == 1 else '(p, n)'} arrays), got {shape}")
    out = []
    for c, v in enumerate(items):
        v = np.asarray(v, dtype=float)
        if v.ndim != ndim:
            raise ValueError(f"{name}[{c}] must have {ndim} dimension(s), got shape {v.shape}")
        _check_finite(f"{name}[{c}]", v)
        out.append(v)
    return out


def _check_inputs(y, a, regressor_noise) -> tuple[list, list, list | None, list | None]:
    ys = _channels(y, "y", 1)
    a_list = _channels(a, "a", 2)
    if len(a_list) != len(ys):
        raise ValueError(f"a has {len(a_list)} channels, y has {len(ys)}")
    n, p = ys[0].size, a_list[0].shape[0]
    for c, (yc, ac) in enumerate(zip(ys, a_list)):
        if yc.size != n or ac.shape != (p, n):
            raise ValueError(f"channel {c}: y {yc.shape} and a {ac.shape} must be ({n},) and ({p}, {n}) "
                             "like channel 0")
    if regressor_noise is None:
        return ys, a_list, None, None
    if not (isinstance(regressor_noise, (list, tuple)) and len(regressor_noise) == 2):
        raise ValueError("regressor_noise must be a pair (simulated measured regressors, their noise)")
    sims = []
    for k, what in enumerate(("regressor_noise[0]", "regressor_noise[1]")):
        s = _channels(regressor_noise[k], what, 2)
        if len(s) != len(ys) or any(v.shape != (p, n) for v in s):
            raise ValueError(f"{what} must be {len(ys)} channels of ({p}, {n}) like a, got "
                             f"{[v.shape for v in s]}")
        sims.append(s)
    return ys, a_list, sims[0], sims[1]


def _window(spec: Window, n: int) -> np.ndarray:
    try:
        w = signal.get_window(spec, n, fftbins=False)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"options.window {spec!r} is not a scipy.signal window: {exc}") from exc
    return np.asarray(w, dtype=float)


def _spectra(ys, a_list, sim_a, sim_e, fs: float, band: tuple[float, float], window: Window,
             weights: np.ndarray | None = None) -> _Spectra:
    n = fast_length(ys[0].size)  # small prime factors: up to ~6x faster transforms (<= 0.1 % shorter)
    p = a_list[0].shape[0]
    f = sp_fft.rfftfreq(n, 1.0 / fs)
    sel = (f >= band[0]) & (f <= band[1])
    m = int(sel.sum())
    if 2 * m * len(ys) <= p:
        raise ValueError(f"options.band {band} Hz holds {m} Fourier bins of {n} samples: too few for {p} parameters")
    w = _window(window, n)
    kappa = 1.0
    if weights is not None:  # the gaps: zero there, ramped at their edges (same weight on data and regressors)
        taper = w
        w = w * _checked_weights(weights, ys[0].size)[:n]
        kappa = gaps.variance_factor(w) / gaps.variance_factor(taper)

    def transform(rows: list[np.ndarray]) -> np.ndarray:
        # channel by channel and cut to the band at once: the full complex spectra are never all held
        out = np.empty((len(rows), *rows[0].shape[:-1], m), dtype=complex)
        for c, r in enumerate(rows):
            np.compress(sel, sp_fft.rfft(r[..., :n] * w, axis=-1), axis=-1, out=out[c])
        return out

    a_spec = transform(a_list)
    scale = np.sqrt(np.sum(np.abs(a_spec) ** 2, axis=(0, 2)))
    if np.any(scale == 0):
        raise ValueError(f"a: regressor(s) {np.flatnonzero(scale == 0).tolist()} are identically zero in the band")
    a_spec /= scale[None, :, None]
    sims = [None, None]
    if sim_a is not None:
        sims = [transform(s) / scale[None, :, None] for s in (sim_a, sim_e)]
    return _Spectra(transform(ys), a_spec, scale, sims[0], sims[1], f[sel], float(w @ w), kappa)


def _checked_weights(weights: np.ndarray, n: int) -> np.ndarray:
    weights = np.asarray(weights, dtype=float)
    if weights.shape != (n,) or not np.all((weights >= 0) & (weights <= 1)):
        raise ValueError(f"weights must be ({n},) values in [0, 1] (the gap mask), got shape {weights.shape}")
    return weights


def _smooth(x: np.ndarray, bins: int) -> np.ndarray:
    """Leave-one-out boxcar over ``bins`` neighbours along axis 0 (bin k itself excluded),
    normalised by the bins present at the band edges."""
    if bins <= 1:
        raise ValueError(f"options.smooth_bins must be at least 2 (the average leaves each bin out), got {bins}")
    m = x.shape[0]
    # direct sums, not differences of a running sum: red spectra span many decades of power,
    # and a cumulative sum would cancel the small high-frequency powers against the large ones
    kernel = np.ones(bins)
    start = bins - 1 - bins // 2
    cols = x.reshape(m, -1)
    sums = np.stack([np.convolve(cols[:, j], kernel)[start: start + m] for j in range(cols.shape[1])], axis=1)
    lo = np.clip(np.arange(m) - bins // 2, 0, m)
    hi = np.clip(np.arange(m) - bins // 2 + bins, 0, m)
    count = (hi - lo)[:, None]
    return ((sums - cols) / np.maximum(count - 1, 1)).reshape(x.shape)


def _cross_spectrum(resid: np.ndarray, bins: int) -> np.ndarray:
    """Smoothed :math:`R_k R_k^H` (m, C, C) from residual spectra (C, m)."""
    return _smooth(np.einsum("ck,dk->kcd", resid, resid.conj()), bins)


def _inverse_spectrum(s: np.ndarray, rcond: float) -> np.ndarray:
    """Per-bin pseudo-inverse of Hermitian (m, C, C), scaled to unit diagonal first."""
    diag = np.real(np.einsum("kcc->kc", s))
    # a channel with no residual power at all (noiseless simulation): floor relative to its mean
    level = diag.mean(axis=0)
    floor = np.where(level > 0, level, 1.0) * np.finfo(float).eps
    d = np.sqrt(np.maximum(diag, floor[None, :]))
    if s.shape[1] == 1:
        return (1.0 / d**2)[:, :, None].astype(complex)
    scaled = s / (d[:, :, None] * d[:, None, :])
    lam, v = np.linalg.eigh(scaled)
    keep = lam > rcond * lam[:, -1:]
    inv_lam = np.where(keep, 1.0 / np.where(keep, lam, 1.0), 0.0)
    inv = np.einsum("kci,ki,kdi->kcd", v, inv_lam, v.conj())
    return inv / (d[:, :, None] * d[:, None, :])


def _in_bins(x: np.ndarray, sel: np.ndarray | slice) -> np.ndarray:
    """The bins ``sel`` (mask or slice) of spectra (C, p, m), C-contiguous."""
    return x[..., sel] if isinstance(sel, slice) else np.compress(sel, x, axis=-1)


def _weighted_products(left: np.ndarray, weight: np.ndarray, right: np.ndarray) -> np.ndarray:
    r""":math:`2\sum_k \mathrm{Re}(L_k^H W_k R_k)` for L (C, p, m), W (m, C, C), R (C, q, m) -> (p, q),
    in real GEMMs, one per channel c: :math:`\mathrm{Re}(\bar l\,z) = l_r z_r + l_i z_i` on the
    interleaved parts, Z = W R (:func:`tqpipe.estimation.binwise.weighted_spectra`)."""
    z = weighted_spectra(weight, right)
    return 2.0 * sum(interleaved(left[c]) @ interleaved(z[c]).T for c in range(z.shape[0]))


def _solve(normal: np.ndarray, rhs: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray, float]:
    """Solution, inverse and condition number of a (possibly non-symmetric) p×p system, scaled to unit diagonal."""
    diag = np.diag(normal)
    if not np.all(diag > 0):
        raise ValueError(f"{what} has non-positive diagonal element(s) {np.flatnonzero(~(diag > 0)).tolist()}")
    d = np.sqrt(diag)
    scaled = normal / np.outer(d, d)
    sym = linalg.eigvalsh((scaled + scaled.T) / 2)
    if not sym[0] > sym[-1] * scaled.shape[0] * np.finfo(float).eps:
        raise ValueError(f"{what} is not positive definite (smallest scaled eigenvalue {sym[0]:.3g}, largest "
                         f"{sym[-1]:.3g})")
    u, s, vt = linalg.svd(scaled)
    inv = ((vt.T / s) @ u.T) / np.outer(d, d)
    return inv @ rhs, inv, float(s[0] / s[-1])


def _fit(sp: _Spectra, weight: np.ndarray) -> tuple[np.ndarray, ...]:
    """One GLS fit (scaled parameters) with per-bin weights: theta, N, N^-1, cond, bread."""
    normal = _weighted_products(sp.a, weight, sp.a)
    normal = (normal + normal.T) / 2
    rhs = _weighted_products(sp.a, weight, sp.y[:, None, :])[:, 0]
    if sp.sim_a is None:
        theta, inv, cond = _solve(normal, rhs, "the normal matrix N")
        return theta, normal, inv, cond, inv
    gram = _weighted_products(sp.sim_a, weight, sp.sim_e)
    theta, bread, cond = _solve(normal - gram, rhs, "regressor_noise: N - G (the noise term as large as the "
                                "signal in some direction; the correction does not apply)")
    return theta, normal, linalg.pinvh(normal), cond, bread


def _sub_band_fisher(sp: _Spectra, weight: np.ndarray, band: tuple[float, float]) -> np.ndarray:
    """N^-1 (scaled parameters) from the bins of ``band`` alone, with the final weights."""
    sel = (sp.frequency >= band[0]) & (sp.frequency <= band[1])
    p = sp.a.shape[1]
    if np.count_nonzero(sel) * sp.a.shape[0] <= p:
        raise ValueError(f"options.sub_bands: {band} Hz holds {np.count_nonzero(sel)} fitted bins, too few for "
                         f"{p} parameters (it must lie inside options.band)")
    a = _in_bins(sp.a, sel)
    normal = _weighted_products(a, weight[sel], a)
    return _solve((normal + normal.T) / 2, np.zeros(p), f"the normal matrix of sub-band {band} Hz")[1]


def sensing_normals(sp: _Spectra, weight: np.ndarray, sel: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    r"""How the Fisher matrix N moves with the sensing noise, from the noise-only realisation (scaled parameters).

    With measured regressors :math:`A = A_t + sE` (sensing noise scaled by s),
    :math:`N(s) = N(1) + (s-1)\,X + (s^2-1)\,N_{ee}`: :math:`N_{ee} = 2\sum_k \mathrm{Re}(\hat E_k^H W_k
    \hat E_k)` and the loop's cross term :math:`X = (G - N_{ee}) + (G - N_{ee})^\top`, with G the
    errors-in-variables term (the loop feeds the sensing noise into the true angles). Returns
    :math:`(N_{ee}, X)` on the bins ``sel`` (all by default) with the final weights W.
    """
    sel = slice(None) if sel is None else sel
    e = _in_bins(sp.sim_e, sel)
    n_ee = _weighted_products(e, weight[sel], e)
    gram = _weighted_products(_in_bins(sp.sim_a, sel), weight[sel], e)
    cross = (gram - n_ee) + (gram - n_ee).T
    return (n_ee + n_ee.T) / 2, cross


def _validated(y, a, fs: float, options: FdOptions, regressor_noise, weights=None) -> tuple:
    ys, a_list, sim_a, sim_e = _check_inputs(y, a, regressor_noise)
    fs = float(fs)
    if not (np.isfinite(fs) and fs > 0):
        raise ValueError(f"fs must be a positive number, got {fs!r}")
    band = check_band(options.band, fs, name="options.band")
    if int(options.iterations) != options.iterations or options.iterations < 0:
        raise ValueError(f"options.iterations must be a non-negative integer, got {options.iterations!r}")
    if int(options.smooth_bins) != options.smooth_bins or options.smooth_bins < 2:
        raise ValueError(f"options.smooth_bins must be an integer >= 2, got {options.smooth_bins!r}")
    return ys, a_list, fs, band, _spectra(ys, a_list, sim_a, sim_e, fs, band, options.window, weights)


def _estimate(sp: _Spectra, ys: list[np.ndarray], a_list: list[np.ndarray], fs: float, options: FdOptions
              ) -> FdEstimate:
    """The iterated fit on prepared spectra; ``ys``, ``a_list`` for the time-domain residual."""
    n_chan, m = sp.y.shape
    weight = np.broadcast_to(np.eye(n_chan, dtype=complex), (m, n_chan, n_chan))
    theta, normal, inv, cond, bread = _fit(sp, weight)
    s_k = np.ones((m, n_chan, n_chan))
    for it in range(int(options.iterations)):
        resid = sp.y - np.einsum("cpk,p->ck", sp.a, theta)
        s_k = _cross_spectrum(resid, int(options.smooth_bins))
        weight = _inverse_spectrum(s_k, float(options.rcond))
        new, normal, inv, cond, bread = _fit(sp, weight)
        step = np.max(np.abs(new - theta) / np.sqrt(np.diag(inv)))
        log.debug("fd iteration %d: largest change %.3g sigma", it + 1, step)
        theta = new
    scale = sp.scale
    theta_out = theta / scale
    scale = scale / np.sqrt(sp.kappa)  # the covariances below carry the gap mask's κ
    fisher = inv / np.outer(scale, scale)
    cov = fisher if sp.sim_a is None else (bread @ normal @ bread.T) / np.outer(scale, scale)
    n = fast_length(ys[0].size)
    residual = np.stack([yc[:n] - theta_out @ ac[:, :n] for yc, ac in zip(ys, a_list)])
    psd = s_k * (2.0 / (fs * sp.window_power)) if options.iterations else np.full(s_k.shape, np.nan)
    band = (float(sp.frequency[0]), float(sp.frequency[-1]))
    log.info("fd: %d channel(s), %d parameters, %d bins in %.3g-%.3g Hz, %d iteration(s), condition %.3g%s",
             n_chan, sp.a.shape[1], m, *band, options.iterations, cond, ", EIV-corrected" if sp.sim_a is not None
             else "")
    subs, sensing = [], []
    unscale = np.outer(scale, scale)  # scaled-parameter normal matrices -> N in the units of θ
    for sub in options.sub_bands:
        lo, hi = check_band(sub, fs, name="options.sub_bands")
        f_sub = _sub_band_fisher(sp, weight, (lo, hi)) / unscale
        subs.append((f_sub + f_sub.T) / 2)
        if sp.sim_a is not None:
            sensing.append(tuple(x * unscale for x in sensing_normals(
                sp, weight, (sp.frequency >= lo) & (sp.frequency <= hi))))
    whole = None if sp.sim_a is None else tuple(x * unscale for x in sensing_normals(sp, weight))
    return FdEstimate(theta_out, (cov + cov.T) / 2, (fisher + fisher.T) / 2, residual, sp.frequency, psd,
                      float(np.sqrt(cond)), tuple(options.band), m, int(options.iterations), sp.sim_a is not None,
                      sub_band_fisher=tuple(subs), variance_factor=sp.kappa, sensing_normal=whole,
                      sub_band_sensing_normal=tuple(sensing))


@dataclass(frozen=True)
class FdTransforms:
    """fd's transforms of one problem (:func:`fd_transforms`): everything its fits read. The
    regressor noise is held as spectra only, so a caller that drops its own time-domain copies
    frees them while the fits run."""

    spectra: _Spectra
    y: list  # the C channel series (n,), for the time-domain residual
    a: list  # their measured regressors (p, n)
    fs: float
    options: FdOptions

    def without_regressor_noise(self) -> FdTransforms:
        """The same transforms for plain fd (no errors-in-variables term)."""
        return dataclasses.replace(self, spectra=dataclasses.replace(self.spectra, sim_a=None, sim_e=None))


def fd_transforms(y: np.ndarray | Sequence[np.ndarray], a: np.ndarray | Sequence[np.ndarray], fs: float,
                  options: FdOptions, regressor_noise: tuple | None = None, weights: np.ndarray | None = None
                  ) -> FdTransforms:
    """The checked inputs of :func:`fd_estimate` and their tapered in-band spectra (same arguments)."""
    ys, a_list, fs, _, sp = _validated(y, a, fs, options, regressor_noise, weights)
    return FdTransforms(sp, ys, a_list, fs, options)


def fd_fit(transforms: FdTransforms, each_channel: bool = False) -> FdEstimate:
    """The estimate of :func:`fd_estimate` from its transforms (``each_channel`` as there)."""
    sp, ys, a_list, fs, options = (transforms.spectra, transforms.y, transforms.a, transforms.fs,
                                   transforms.options)
    joint = _estimate(sp, ys, a_list, fs, options)
    if not each_channel:
        return joint
    single = []
    for c in range(len(ys)):
        one = slice(c, c + 1)
        sims = (None, None) if sp.sim_a is None else (sp.sim_a[one], sp.sim_e[one])
        sub = _Spectra(sp.y[one], sp.a[one], sp.scale, *sims, sp.frequency, sp.window_power, sp.kappa)
        single.append(_estimate(sub, ys[one], a_list[one], fs, dataclasses.replace(options, sub_bands=())))
    return dataclasses.replace(joint, channels=tuple(single))


def fd_estimate(
    y: np.ndarray | Sequence[np.ndarray],
    a: np.ndarray | Sequence[np.ndarray],
    fs: float,
    options: FdOptions,
    regressor_noise: tuple | None = None,
    each_channel: bool = False,
    weights: np.ndarray | None = None,
) -> FdEstimate:
    """Whittle / frequency-domain GLS estimate of θ from C channels jointly (module docstring).

    ``y`` (C, n) raw (not band-passed) channel series; ``a`` (C, p, n) their measured
    regressors (lists of C arrays are accepted and not stacked); ``regressor_noise``:
    ``(sim_measured, sim_noise)``, each shaped like ``a``, the measured regressors and their
    sensing-noise part from an independent simulation, for the errors-in-variables correction
    (None: plain fd). The series are shortened by at most 0.1 % to a fast FFT length.
    ``each_channel``: also fit every channel alone (``FdEstimate.channels``), from the same
    transforms. ``weights`` (n,): the gap mask of every channel (:func:`tqpipe.gaps.ramp_weights`),
    multiplied into the taper; the covariances carry its κ. The two steps apart:
    :func:`fd_transforms`, then :func:`fd_fit`.
    """
    return fd_fit(fd_transforms(y, a, fs, options, regressor_noise, weights), each_channel)
