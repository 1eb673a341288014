"""Frequency-domain covariance pieces: smoothed periodograms, the spectral sandwich, the Fisher matrix."""

from __future__ import annotations

import logging
import numpy as np
from scipy import fft as sp_fft
from scipy import linalg

log = logging.getLogger(__name__)

#: default relative eigenvalue cut-off of the scaled pseudo-inverses (rotation averages, Fisher matrix)
JOINT_RCOND = 1e-10


class CovarianceSigmas:
    """``sigma`` and ``fisher_sigma`` of a result with ``covariance`` and ``fisher_covariance``."""

    covariance: np.ndarray
    fisher_covariance: np.ndarray

    @property
    def sigma(self) -> np.ndarray:
        return np.sqrt(np.diag(self.covariance))

    @property
    def fisher_sigma(self) -> np.ndarray:
        return np.sqrt(np.diag(self.fisher_covariance))


def _smooth_bins(x: np.ndarray, smooth_bins: int) -> np.ndarray:
    """Boxcar average over ``smooth_bins`` neighbouring Fourier bins (real or complex)."""
    if smooth_bins > 1:
        kernel = np.ones(smooth_bins) / smooth_bins
        x = np.convolve(x, kernel, mode="same")
    return x


def residual_psd_bins(residual: np.ndarray, smooth_bins: int) -> np.ndarray:
    """Smoothed periodogram |R_k|^2 (rFFT bins, unnormalised) of the fit residual."""
    return _smooth_bins(np.abs(sp_fft.rfft(residual)) ** 2, smooth_bins)


def _two_sided_weights(n_bins: int, n: int) -> np.ndarray:
    """rFFT-bin weights turning a one-sided sum into the full two-sided DFT sum."""
    weights = np.full(n_bins, 2.0)
    weights[0] = 1.0
    if n % 2 == 0:
        weights[-1] = 1.0  # Nyquist bin has no negative-frequency partner
    return weights


def row_spectra(rows: np.ndarray) -> np.ndarray:
    """rFFT of the rows (p, n), (p, n//2+1) complex and C-contiguous: the form
    :func:`_spectral_meat` and :func:`_fisher_covariance` multiply."""
    return np.ascontiguousarray(sp_fft.rfft(rows, axis=-1))


def interleaved(spec: np.ndarray) -> np.ndarray:
    r"""A complex (..., m) array as the real (..., 2m) array of its real and imaginary parts side by
    side, a view of it (a copy first if it is not C-contiguous): :math:`\mathrm{Re}(\sum_k x_k \bar z_k) =
    \sum_k (x^r_k z^r_k + x^i_k z^i_k)` is then one real dot product, so one GEMM of BLAS
    (the ``.real`` and ``.imag`` views have stride 2, which numpy's matmul cannot hand to BLAS,
    and copying them into planes costs as much as the products)."""
    return np.ascontiguousarray(spec).view(np.float64)


def _spectral_meat(left: np.ndarray, right: np.ndarray, power: np.ndarray, n: int) -> np.ndarray:
    r"""Frequency-domain :math:`X^\top \Sigma Z` for stationary (cross-)covariance :math:`\Sigma`.

    ``left`` (p, m) and ``right`` (q, m) are the rFFTs of the rows of X and Z as
    :func:`row_spectra`; ``power`` (m,) is :math:`S_k = \langle R^{(l)}_k R^{(r)*}_k\rangle / n`,
    real for an auto spectrum, complex for a cross spectrum. With :math:`\Sigma_{tu} = c(t-u)`
    (circulant approximation) :math:`X^\top\Sigma Z = \frac1n\sum_k X_k^* S_k Z_k^\top` over all
    n bins; bins k and −k are complex conjugates for real inputs, hence the real part of the
    weighted one-sided sum (written here in its conjugate, equal-real-part form
    :math:`\sum_k X_k S_k^* Z_k^{*\top}`).
    """
    weights = _two_sided_weights(left.shape[1], n)
    w = weights * (np.conj(power) if np.iscomplexobj(power) else power)
    # Re[(X w) Z^H] in real arithmetic: one real GEMM on the interleaved parts
    if np.iscomplexobj(w):
        weighted = interleaved(left * w)
    else:
        weighted = interleaved(left) * np.repeat(w, 2)
    return (weighted @ interleaved(right).T) / n


def _scaled_pinvh(mat: np.ndarray, rcond: float, what: str) -> np.ndarray:
    """Pseudo-inverse after scaling to unit diagonal, so ``rcond`` does not depend on parameter units."""
    diag = np.diag(mat)
    if not np.all(diag > 0):
        raise ValueError(f"{what} has non-positive diagonal element(s) {np.flatnonzero(~(diag > 0)).tolist()}")
    d = np.sqrt(diag)
    return linalg.pinvh(mat / np.outer(d, d), rtol=rcond) / np.outer(d, d)


def _fisher_covariance(spec: np.ndarray, power: np.ndarray, n: int, fs: float,
                       band: tuple[float, float]) -> np.ndarray:
    r"""Cramér–Rao covariance :math:`F^{-1}`, :math:`F = \sum_k \hat r_k^* \hat r_k^\top / S_n(f_k)`
    over the pass band's Fourier bins (regressor rFFTs ``spec`` as :func:`row_spectra`,
    residual power per bin)."""
    weights = _two_sided_weights(spec.shape[1], n)
    f = sp_fft.rfftfreq(n, 1 / fs)
    inband = (f >= band[0]) & (f <= band[1]) & (power > 0)
    s = interleaved(np.compress(inband, spec, axis=1))  # a C-contiguous copy of the band's bins
    fisher = ((s * np.repeat(weights[inband] / power[inband], 2)) @ s.T) / n
    return _scaled_pinvh(fisher, JOINT_RCOND, "Fisher matrix")
