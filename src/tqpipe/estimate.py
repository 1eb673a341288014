r"""Least-squares estimation of the TTL coupling parameters (DESIGN §4.5).

Model in a null channel :math:`y(t) = \sum_p \theta_p\, r_p(t) + n(t)` with the 48
regressors :math:`r_p` (measured DWS angles, and the same angles times :math:`t - t_0`,
propagated through the channel as RX or TX contributions) and noise :math:`n`.

Procedure:

1. the same zero-phase band-pass (Butterworth, ``sosfiltfilt``) on data and regressors;
   ``edge`` seconds at both ends are discarded because the filter's start-up transients
   live there;
2. columns scaled to unit norm; least squares by SVD; the condition number of the scaled
   design matrix is reported;
3. covariance of the estimate from the fit residual. The residual is band-limited and
   coloured, so the white-noise formula :math:`\hat\sigma^2 (A^\top A)^{-1}` would treat the
   filtered samples as independent. We use the sandwich form
   :math:`(A^\top A)^{-1} A^\top \Sigma A (A^\top A)^{-1}` with :math:`A^\top\Sigma A`
   evaluated in the frequency domain from a smoothed periodogram of the residual
   (stationary noise: :math:`\Sigma` is Toeplitz and diagonal in Fourier space);
4. the Fisher (Cramér–Rao) bound for the same band and data: :math:`F = \sum_k
   \hat r_k^* \hat r_k^\top / S_n(f_k)` over the band's Fourier bins, with :math:`S_n` the
   same residual PSD. It assumes exactly known regressors; the gap between estimator scatter
   and this bound shows the errors-in-variables effect of the DWS sensing noise.

The inverse-variance-weighted combination of several estimates (the paper's average over
the three rotations of a channel) uses the full covariances.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg, signal


@dataclass(frozen=True)
class FitResult:
    """Outcome of one least-squares fit."""

    estimate: np.ndarray  # (p,)
    covariance: np.ndarray  # (p, p), sandwich with the residual spectrum
    naive_covariance: np.ndarray  # (p, p), white-residual formula
    fisher_covariance: np.ndarray  # (p, p), Cramér–Rao with the residual spectrum
    condition_number: float
    residual_rms: float
    signal_rms: float  # rms of the fitted TTL model in the band
    n_samples: int

    @property
    def sigma(self) -> np.ndarray:
        return np.sqrt(np.diag(self.covariance))

    @property
    def fisher_sigma(self) -> np.ndarray:
        return np.sqrt(np.diag(self.fisher_covariance))


def check_band(band: tuple[float, float], fs: float, name: str = "band") -> tuple[float, float]:
    """Validate a pass band (Hz) against the sampling rate."""
    lo, hi = (float(b) for b in band)
    nyq = fs / 2
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi < nyq):
        raise ValueError(f"{name} = ({lo}, {hi}) Hz must satisfy 0 < low < high < fs/2 = {nyq} Hz")
    return lo, hi


def bandpass(x: np.ndarray, fs: float, band: tuple[float, float], order: int = 8) -> np.ndarray:
    """Zero-phase Butterworth band-pass along the last axis (``order`` per pass)."""
    lo, hi = check_band(band, fs)
    sos = signal.butter(order, [lo, hi], btype="bandpass", fs=fs, output="sos")
    return signal.sosfiltfilt(sos, x, axis=-1)


def _check_finite(name: str, x: np.ndarray) -> None:
    if not np.all(np.isfinite(x)):
        bad = np.argwhere(~np.isfinite(np.atleast_2d(x)))[0]
        raise ValueError(f"{name} contains NaN or inf (first at index {tuple(int(i) for i in bad)})")


def residual_psd_bins(residual: np.ndarray, smooth_bins: int) -> np.ndarray:
    """Smoothed periodogram |R_k|^2 (rFFT bins, unnormalised) of the fit residual."""
    power = np.abs(np.fft.rfft(residual)) ** 2
    if smooth_bins > 1:
        kernel = np.ones(smooth_bins) / smooth_bins
        power = np.convolve(power, kernel, mode="same")
    return power


def fit(
    data: np.ndarray,
    regressors: np.ndarray,
    fs: float,
    band: tuple[float, float],
    edge: float = 200.0,
    filter_order: int = 8,
    smooth_bins: int = 64,
    prefiltered: bool = False,
) -> FitResult:
    """Band-passed least squares of ``data`` (n,) on ``regressors`` (p, n).

    ``prefiltered``: data and regressors already band-passed (the caller shares one filtering
    between fits); the ``edge`` cut is applied in either case.
    """
    y = np.asarray(data, dtype=float)
    a = np.asarray(regressors, dtype=float)
    if y.ndim != 1 or a.ndim != 2 or a.shape[1] != y.shape[0]:
        raise ValueError(f"data must be (n,) and regressors (p, n); got {y.shape} and {a.shape}")
    _check_finite("data", y)
    _check_finite("regressors", a)
    lo, hi = check_band(band, fs)
    if not prefiltered:
        y = bandpass(y, fs, (lo, hi), filter_order)
        a = bandpass(a, fs, (lo, hi), filter_order)
    cut = int(round(edge * fs))
    if 2 * cut >= y.size - a.shape[0]:
        raise ValueError(f"edge = {edge} s leaves too few samples ({y.size} in all) for {a.shape[0]} parameters")
    y, a = y[cut: y.size - cut], a[:, cut: a.shape[1] - cut]
    n, p = y.size, a.shape[0]

    scale = np.linalg.norm(a, axis=1)
    if np.any(scale == 0):
        raise ValueError(f"regressor(s) {np.flatnonzero(scale == 0).tolist()} are identically zero in the band")
    design = (a / scale[:, None]).T  # (n, p), unit columns
    u, s, vt = linalg.svd(design, full_matrices=False, lapack_driver="gesdd")
    cond = float(s[0] / s[-1])
    theta_scaled = vt.T @ ((u.T @ y) / s)
    theta = theta_scaled / scale
    resid = y - design @ theta_scaled

    # (A^T A)^{-1} in parameter units
    v_over_s2 = vt.T / s**2
    ata_inv = (v_over_s2 @ vt) / np.outer(scale, scale)
    dof = max(n - p, 1)
    naive = ata_inv * (resid @ resid / dof)

    # frequency-domain sandwich: A^T Σ A = (1/n) Σ_k A_k^* A_k^T |R_k|^2 / n (two-sided sum)
    power = residual_psd_bins(resid, smooth_bins) / n
    spec = np.fft.rfft(a, axis=1)  # (p, n//2+1)
    weights = np.full(spec.shape[1], 2.0)
    weights[0] = 1.0
    if n % 2 == 0:
        weights[-1] = 1.0
    meat = ((spec * (weights * power)) @ spec.conj().T).real / n
    cov = ata_inv @ meat @ ata_inv

    # Fisher with the same residual spectrum, restricted to the pass band
    f = np.fft.rfftfreq(n, 1 / fs)
    inband = (f >= lo) & (f <= hi) & (power > 0)
    fisher = ((spec[:, inband] * (weights[inband] / power[inband])) @ spec[:, inband].conj().T).real / n
    fisher_cov = linalg.pinvh(fisher)
    model = y - resid
    return FitResult(theta, cov, naive, fisher_cov, cond, float(np.sqrt(resid @ resid / n)),
                     float(np.sqrt(model @ model / n)), n)


def combine_ivw(estimates: list[np.ndarray], covariances: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    r"""Inverse-variance-weighted mean with full covariances.

    :math:`\hat\theta = (\sum_r C_r^{-1})^{-1} \sum_r C_r^{-1}\hat\theta_r`, covariance
    :math:`(\sum_r C_r^{-1})^{-1}` — which assumes independent estimates; for the three
    rotations of one channel it is optimistic (their noise is shared).
    """
    if not estimates or len(estimates) != len(covariances):
        raise ValueError("combine_ivw needs as many covariances as estimates (at least one)")
    info = np.zeros_like(covariances[0])
    weighted = np.zeros_like(estimates[0])
    for theta, cov in zip(estimates, covariances):
        inv = linalg.pinvh(cov)
        info += inv
        weighted += inv @ theta
    cov = linalg.pinvh(info)
    return cov @ weighted, cov


# ----------------------------------------------------------------------------- regressors

#: parameter layout, identical to ``ttl_coefficients`` of the measurement file
DIRECTIONS = ("rx", "tx")
ANGLES = ("eta", "phi")
TERMS = ("constant", "drift")


def parameter_names() -> list[str]:
    """The 48 parameter labels ``{mosa}_{direction}_{angle}_{term}`` in storage order."""
    from .labels import MOSAS

    return [f"{m}_{d}_{a}_{t}" for m in MOSAS for d in DIRECTIONS for a in ANGLES for t in TERMS]


def build_regressors(combination, eta: np.ndarray, phi: np.ndarray, dt: np.ndarray, delays,
                     fs: float, order: int = 31) -> tuple[np.ndarray, slice]:
    r"""The 48 TTL regressors of ``combination`` (an η-level TDI combination), shape (48, n_valid).

    A parameter (MOSA m, direction N, angle α, term τ) multiplies the signal
    :math:`s = \alpha_m\,(t-t_0)^{\tau}` (τ = 0 constant, 1 drift). An RX signal of MOSA ij
    enters :math:`\eta_{ij}` and meets only :math:`P_{ij}`; a TX signal of MOSA ji enters
    :math:`\eta_{ij}` after :math:`D_{ij}` and meets :math:`P_{ij}D_{ij}`. Each η polynomial
    is applied once to its batch of four signals. ``delays`` is a DelayModel (or ltt array)
    with the delays the data TDI used.
    """
    from .labels import MOSAS, reverse
    from .tdi.evaluate import apply_polynomial, as_delay_model

    eta = np.asarray(eta, dtype=float)
    phi = np.asarray(phi, dtype=float)
    n = eta.shape[1]
    for name, arr in (("eta", eta), ("phi", phi)):
        if arr.shape != (len(MOSAS), n):
            raise ValueError(f"DWS {name} angles must be (6, n), got {arr.shape}")
        _check_finite(f"DWS {name} angles", arr)
    dm = as_delay_model(delays, fs)
    index = {m: k for k, m in enumerate(MOSAS)}

    def signals(m: str) -> np.ndarray:
        k = index[m]
        return np.stack([eta[k], eta[k] * dt, phi[k], phi[k] * dt])  # (angle, term) order

    pieces: dict[tuple[str, str], tuple[np.ndarray, slice]] = {}
    for ij in MOSAS:
        name = f"eta_{ij}"
        if name not in combination.measurements:
            continue
        poly = combination.polynomial(name)
        pieces[(ij, "rx")] = apply_polynomial(poly, signals(ij), dm, fs, order)
        pieces[(reverse(ij), "tx")] = apply_polynomial(poly, signals(reverse(ij)), dm, fs, order,
                                                       append=[f"D_{ij}"])
    if not pieces:
        raise ValueError(f"{combination.name}: no eta_ij measurement in the combination")
    start = max(sl.start for _, sl in pieces.values())
    stop = min(sl.stop for _, sl in pieces.values())
    out = np.zeros((len(parameter_names()), stop - start))
    for (m, direction), (vals, sl) in pieces.items():
        d = DIRECTIONS.index(direction)
        base = (index[m] * 2 + d) * 4
        out[base: base + 4] = vals[:, start - sl.start: stop - sl.start]
    return out, slice(start, stop)
