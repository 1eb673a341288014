r"""Multivariate errors-in-variables prediction of the least-squares bias.

With the band-passed regressors of the true angles :math:`A_x` (p, n) and of the DWS sensing
noise :math:`A_n` (same band-pass, same cut), measured regressors :math:`A = A_x + A_n` and
data :math:`y = A_x^\top\theta + \nu`, least squares gives, to the order in which the sample
Gram matrices stand for their expectations and the noise is uncorrelated with the true
angles,

.. math:: E[\hat\theta] = (\Sigma_x + \Sigma_n)^{-1}\Sigma_x\,\theta,
   \qquad \Sigma_x = A_x A_x^\top,\ \Sigma_n = A_n A_n^\top .

:math:`\Sigma_n` comes from an independent realisation of the sensing noise (the noise-only
loop simulation) propagated like the data's regressors. Keeping the full p×p matrices keeps
the cross-terms between regressors that the null channel correlates; the one-parameter
approximation :math:`1/(1 + \Sigma_{n,pp}/\Sigma_{x,pp})` per parameter drops them.

The rotations of a channel are combined with the linear weights of the estimate's own
combination (:func:`combined_prediction`), treating those weights as fixed.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy import linalg

from .combine import combine_ivw, combine_stacked

log = logging.getLogger(__name__)


def gram(regressors: np.ndarray) -> np.ndarray:
    """:math:`A A^\top` of band-passed, edge-cut regressors (p, n): Σ_x of the true ones, Σ_n of their noise."""
    a = np.asarray(regressors, dtype=float)
    if a.ndim != 2:
        raise ValueError(f"regressors must be a (p, n) array, got shape {a.shape}")
    return a @ a.T


def grams(true_regressors: np.ndarray, noise_regressors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Σ_x, Σ_n) = (A_x A_xᵀ, A_n A_nᵀ) of band-passed, equally cut regressors (p, n) each."""
    ax = np.asarray(true_regressors, dtype=float)
    an = np.asarray(noise_regressors, dtype=float)
    if ax.ndim != 2 or ax.shape != an.shape:
        raise ValueError(f"true and noise regressors must be equal (p, n) arrays, got {ax.shape} and {an.shape}")
    return gram(ax), gram(an)


def predicted_estimate(sigma_x: np.ndarray, sigma_n: np.ndarray, theta: np.ndarray) -> np.ndarray:
    r""":math:`(\Sigma_x + \Sigma_n)^{-1}\Sigma_x\theta`, solved after scaling to unit diagonal
    (constant and drift regressors differ by orders of magnitude in norm)."""
    sx, sn = np.asarray(sigma_x, dtype=float), np.asarray(sigma_n, dtype=float)
    theta = np.asarray(theta, dtype=float)
    p = theta.size
    if sx.shape != (p, p) or sn.shape != (p, p):
        raise ValueError(f"sigma_x {sx.shape} and sigma_n {sn.shape} must be ({p}, {p}) for {p} parameters")
    total = sx + sn
    scale = np.sqrt(np.diag(total))
    if not np.all(scale > 0):
        raise ValueError(f"regressor(s) {np.flatnonzero(~(scale > 0)).tolist()} are identically zero in the band")
    unit = total / np.outer(scale, scale)
    return linalg.solve((unit + unit.T) / 2, (sx @ theta) / scale, assume_a="pos") / scale


def combined_prediction(rotation_grams: Sequence[tuple[np.ndarray, np.ndarray]], theta: np.ndarray,
                        combination: str, covariances: Sequence[np.ndarray] | None = None,
                        stacked: np.ndarray | None = None) -> np.ndarray:
    """The per-rotation predictions combined like the estimate: ``ivw`` with the per-rotation
    ``covariances`` (:func:`combine_ivw`), ``joint`` with the ``stacked`` covariance of the
    rotation estimates (:func:`combine_stacked`)."""
    per_rotation = [predicted_estimate(sx, sn, theta) for sx, sn in rotation_grams]
    if combination == "ivw":
        if covariances is None or len(covariances) != len(per_rotation):
            raise ValueError("combined_prediction: ivw needs one covariance per rotation")
        return combine_ivw(per_rotation, list(covariances))[0]
    if combination == "joint":
        if stacked is None:
            raise ValueError("combined_prediction: joint needs the stacked covariance of the rotation estimates")
        return combine_stacked(per_rotation, stacked)[0]
    raise ValueError(f"combination must be 'ivw' or 'joint', got {combination!r}")


def projection(estimate: np.ndarray, truth: np.ndarray, mask: np.ndarray) -> float:
    """Least-squares projection of ``estimate`` on ``truth`` over ``mask``: θ̂·θ / θ·θ."""
    est, tru = np.asarray(estimate)[mask], np.asarray(truth)[mask]
    return float(np.dot(est, tru) / np.dot(tru, tru))


#: why the prediction is missing without the noise-only product
NO_NOISE_ONLY = ("no noise-only jitter product among the inputs (an imported lisainstrument file has no "
                 "noise-only loop simulation)")


def subtracting_prediction(rotation_grams: Sequence[tuple[np.ndarray, np.ndarray] | None],
                           results: Mapping[str, Any], primary: str, combination: str, truth: np.ndarray
                           ) -> tuple[np.ndarray | None, str]:
    """The prediction E[θ̂] (p,) of the estimate that drives the subtraction, or (None, reason).

    It is the least-squares bias, so it needs ``primary`` 'ls' and the Gram matrices of every
    rotation; ``results["ls"]`` holds the per-rotation covariances (``covs``) and, for the
    joint combination, the stacked covariance (``stacked``) the estimate was combined with."""
    if not rotation_grams or any(g is None for g in rotation_grams):
        return None, NO_NOISE_ONLY
    if primary != "ls":
        return None, f"the subtracting estimator is {primary!r}; the prediction is of least squares"
    ls = results["ls"]
    return combined_prediction(rotation_grams, truth, combination, ls["covs"], ls.get("stacked")), ""
