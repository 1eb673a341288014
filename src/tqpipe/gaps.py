r"""Data gaps: which samples an estimate may use, and what masking costs in precision.

A gap is a stretch where the data do not exist (``valid`` false). Every estimator masks it
the same way: data and regressors are multiplied by the same weight :math:`w_t` (0 in the
gap), so :math:`w y = \sum_p \theta_p\,w r_p + w n` holds exactly and the TTL model is
unchanged; only the noise loses samples.

* time-domain estimators (band-pass, then fit): the product is zeroed in the gaps before the
  band-pass and again, after it, within the filter's settling time of every gap edge
  (:func:`eroded`), exactly as the series' ends are cut: there the filter rings on the step
  the gap leaves in the noise;
* ``fd`` and the ASDs of X, Y, Z (no band-pass): the weight rises from 0 at a gap edge to 1
  in a cos² ramp (:func:`ramp_weights`), so the step in the red noise does not leak into
  the band.

The covariances treat the noise as stationary; a weighted series is not, and its bins are
correlated. For locally white noise the variance of a weighted linear estimate is larger by
:math:`\kappa = n\sum w^4/(\sum w^2)^2` (1/kept fraction for a 0/1 mask) than the stationary
formula gives, so every covariance of a masked fit is multiplied by the mask's κ
(:func:`variance_factor`). :math:`\sqrt\kappa` is the precision lost to the gaps, reported
with the estimate.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np

log = logging.getLogger(__name__)


def gap_mask(t: np.ndarray, gaps: Sequence[tuple[float, float]]) -> np.ndarray:
    """``valid`` (bool, like ``t``): false at the times inside any gap ``[start, start + length)``."""
    t = np.asarray(t, dtype=float)
    valid = np.ones(t.shape, dtype=bool)
    for start, length in gaps:
        valid &= ~((t >= start) & (t < start + length))
    return valid


def dilated(valid: np.ndarray, before: int, after: int) -> np.ndarray:
    """``valid`` with every invalid sample k spreading to ``[k - before, k + after]``: what a
    filter or a delay that reads ``before`` samples ahead and ``after`` samples back loses."""
    valid = np.asarray(valid, dtype=bool)
    if valid.all():
        return valid.copy()
    bad = np.concatenate([[0], np.cumsum(~valid)])
    n = valid.size
    idx = np.arange(n)
    lo = np.clip(idx - after, 0, n)
    hi = np.clip(idx + before + 1, 0, n)
    return bad[hi] - bad[lo] == 0


def eroded(valid: np.ndarray, margin: int) -> np.ndarray:
    """``valid`` and more than ``margin`` samples from every invalid sample (O(n))."""
    return dilated(valid, margin, margin)


def ramp_weights(valid: np.ndarray, ramp: int) -> np.ndarray:
    """0 where not ``valid``, rising to 1 over ``ramp`` samples of valid data after (and before)
    each gap in a cos² (Hann) ramp; 1 elsewhere. The series' own ends are not ramped (the
    estimators taper or cut them already)."""
    valid = np.asarray(valid, dtype=bool)
    w = valid.astype(float)
    if valid.all() or ramp < 1:
        return w
    # samples since the last invalid one, and until the next (n where there is none)
    n = valid.size
    idx = np.arange(n)
    last_bad = np.maximum.accumulate(np.where(~valid, idx, -n - ramp))
    next_bad = np.minimum.accumulate(np.where(~valid, idx, 2 * n + ramp)[::-1])[::-1]
    distance = np.minimum(idx - last_bad, next_bad - idx)  # >= 1 on valid samples
    inside = valid & (distance <= ramp)
    w[inside] = np.sin(0.5 * np.pi * distance[inside] / (ramp + 1)) ** 2
    return w


def variance_factor(weights: np.ndarray) -> float:
    r""":math:`\kappa = n\sum w^4/(\sum w^2)^2`: 1 for no mask, 1/kept fraction for a 0/1 mask."""
    w2 = np.asarray(weights, dtype=float) ** 2
    total = w2.sum()
    if not total > 0:
        raise ValueError("the gaps leave no data in the fit window")
    return float(w2.size * np.sum(w2 * w2) / total**2)


def masked_fraction(weights: np.ndarray) -> float:
    """Fraction of the window the mask takes (weight below 1, ramps counted by their deficit)."""
    return float(1.0 - np.mean(np.asarray(weights, dtype=float) ** 2))
