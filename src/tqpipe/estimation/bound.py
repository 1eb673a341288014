r"""Cramér–Rao bound of the TTL residual in a TDI channel, and the data length that meets a requirement.

After subtraction with an estimate :math:`\hat\theta = \theta + \delta\theta` the TTL residual
in a channel (X) is

.. math::  \rho(t) = \theta\cdot R_\mathrm{true}(t) - \hat\theta\cdot R_\mathrm{meas}(t)
           = -\,\delta\theta\cdot R_\mathrm{meas}(t) - \theta\cdot E(t),

with :math:`R` the 48 regressors of the channel and :math:`E = R_\mathrm{meas} - R_\mathrm{true}`
the DWS sensing noise pushed through it. For any unbiased estimator the covariance of
:math:`\delta\theta` is at least the inverse Fisher matrix :math:`C`, so the residual PSD is at
least

.. math::  P_\mathrm{bound}(f) = \sum_{pq} C_{pq}\, S_{pq}(f) + S_{\theta\cdot E}(f),

where :math:`S_{pq}` is the cross-spectrum of the measured regressors in the channel. The first
term falls as 1/T (Fisher information grows with the data length T), the second, the sensing
noise that the subtraction injects with the true coefficients, does not. We evaluate the first
term with the channel's own ASD estimator: with :math:`C = W^\top W` (``bound_weights``) it is
:math:`\sum_i \mathrm{PSD}(w_i\cdot R)`, the summed PSD of K model series formed like any fitted
model; as the ASD estimator is quadratic, that is :math:`\mathrm{tr}(C S)` with S the
estimator's cross-spectral matrices of R (``tqpipe.spectra.tdi_cross_psd``).

:func:`days_to_requirement` solves :math:`P_\mathrm{err}(f)\,T_0/T + P_\mathrm{floor}(f) \le
r(f)^2` for the smallest T at every frequency of the band; it is infinite where the floor alone
exceeds the requirement. It assumes the Fisher information grows linearly in T on the
frequency bins the simulated span resolves (checked once against a multi-day run,
``docs/estimation.md``).
"""

from __future__ import annotations

import logging

import numpy as np

log = logging.getLogger(__name__)

SECONDS_PER_DAY = 86400.0


def bound_weights(covariance: np.ndarray) -> np.ndarray:
    r"""W (K, p) with :math:`W^\top W = C` for a symmetric positive semi-definite covariance.

    Rows are :math:`\sqrt{\lambda_i} v_i^\top` of the eigen-decomposition; eigenvalues below
    zero by rounding are set to zero (their rows dropped).
    """
    c = np.asarray(covariance, dtype=float)
    if c.ndim != 2 or c.shape[0] != c.shape[1]:
        raise ValueError(f"covariance must be a square matrix, got shape {c.shape}")
    if not np.all(np.isfinite(c)):
        raise ValueError("covariance contains NaN or inf")
    sym = (c + c.T) / 2
    lam, v = np.linalg.eigh(sym)
    tol = max(abs(lam).max(), np.finfo(float).tiny) * c.shape[0] * np.finfo(float).eps
    if lam[0] < -1e3 * tol:
        raise ValueError(f"covariance is not positive semi-definite (smallest eigenvalue {lam[0]:.3g}, "
                         f"largest {lam[-1]:.3g})")
    keep = lam > tol
    return (v[:, keep] * np.sqrt(lam[keep])).T


def bound_asd(error_psd: np.ndarray, floor_psd: np.ndarray) -> np.ndarray:
    """ASD of the bound residual from its two PSD terms (estimation error, injected sensing noise)."""
    error_psd, floor_psd = np.asarray(error_psd, dtype=float), np.asarray(floor_psd, dtype=float)
    if error_psd.shape != floor_psd.shape:
        raise ValueError(f"error_psd {error_psd.shape} and floor_psd {floor_psd.shape} differ in shape")
    if np.any(error_psd < 0) or np.any(floor_psd < 0):
        raise ValueError("PSDs must be non-negative")
    return np.sqrt(error_psd + floor_psd)


def days_to_requirement(error_psd: np.ndarray, floor_psd: np.ndarray, requirement_asd: np.ndarray,
                        duration: float) -> float:
    r"""Data length (days) at which the bound meets the requirement at every frequency.

    ``error_psd`` is the estimation-error term at the simulated ``duration`` (s) and scales as
    ``duration``/T; ``floor_psd`` does not scale. Infinite when ``floor_psd`` alone reaches the
    requirement at some frequency. May be shorter than ``duration`` (then the simulated span
    already meets it).
    """
    e = np.asarray(error_psd, dtype=float)
    fl = np.asarray(floor_psd, dtype=float)
    r2 = np.asarray(requirement_asd, dtype=float) ** 2
    if not (e.shape == fl.shape == r2.shape) or e.ndim != 1 or e.size == 0:
        raise ValueError(f"error_psd {e.shape}, floor_psd {fl.shape} and requirement_asd {r2.shape} "
                         "must be the same non-empty 1-D shape")
    if not duration > 0:
        raise ValueError(f"duration must be positive, got {duration!r}")
    margin = r2 - fl
    if np.any(margin <= 0):
        return float("inf")
    return float(duration * np.max(e / margin) / SECONDS_PER_DAY)
