"""Combinations of the rotations of a null channel: the paper's inverse-variance mean and the joint GLS."""

from __future__ import annotations

import logging
import numpy as np
from scipy import fft as sp_fft

from .fit import LinearEstimate
from .spectral import JOINT_RCOND, _scaled_pinvh, _smooth_bins, _spectral_meat

log = logging.getLogger(__name__)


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
    # scaled pseudo-inverses: constants and drifts differ by ~1e10 in variance, and an unscaled
    # cut-off would drop the drift directions
    for k, (theta, cov) in enumerate(zip(estimates, covariances)):
        inv = _scaled_pinvh(cov, JOINT_RCOND, f"covariance {k}")
        info += inv
        weighted += inv @ theta
    cov = _scaled_pinvh(info, JOINT_RCOND, "summed information")
    return cov @ weighted, cov


def _check_rotations(estimates: list[LinearEstimate]) -> tuple[int, int]:
    if not estimates or not all(isinstance(e, LinearEstimate) for e in estimates):
        raise ValueError("estimates must be a non-empty list of LinearEstimate")
    ns = {e.n_samples for e in estimates}
    ps = {e.estimate.size for e in estimates}
    if len(ns) != 1:
        raise ValueError(f"estimates: all rotations must have the same number of samples, got {sorted(ns)}")
    if len(ps) != 1:
        raise ValueError(f"estimates: all rotations must have the same number of parameters, got {sorted(ps)}")
    if len({e.variance_factor for e in estimates}) != 1:
        raise ValueError("estimates: all rotations must carry the same gap mask (variance factors differ)")
    return ns.pop(), ps.pop()


def combine_ivw_estimates(estimates: list[LinearEstimate], smooth_bins: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """Naive :func:`combine_ivw` of LinearEstimates with their own covariances (assumes independence)."""
    _check_rotations(estimates)
    return combine_ivw([e.estimate for e in estimates], [e.covariance(smooth_bins) for e in estimates])


def stacked_covariance(estimates: list[LinearEstimate], smooth_bins: int = 64) -> np.ndarray:
    r"""Covariance (Rp, Rp) of the stacked estimates, blocks :math:`C_{rs} = M_r^\top\Sigma_{rs}M_s`.

    :math:`\Sigma_{rs}` is the stationary cross-covariance of the residuals r and s, from their
    smoothed cross-periodogram :math:`\langle R^{(r)}_k R^{(s)*}_k\rangle/n`; the diagonal blocks
    are the individual sandwiches. The per-bin R×R cross-spectral matrices are averages of
    rank-one Hermitian terms, so C is positive semi-definite by construction. The residuals
    must be time-aligned (see :func:`combine_joint`).
    """
    n, p = _check_rotations(estimates)
    spectra = [sp_fft.rfft(e.residual) for e in estimates]
    cov = np.zeros((len(estimates) * p,) * 2)
    for r, er in enumerate(estimates):
        for s in range(r, len(estimates)):
            es = estimates[s]
            if r == s:  # the auto case: LinearEstimate.covariance's own sandwich
                block = er.sandwich(smooth_bins)
            else:
                power = _smooth_bins(spectra[r] * spectra[s].conj(), smooth_bins) / n
                block = er.bread @ _spectral_meat(er.basis_spectrum, es.basis_spectrum, power, n) @ es.bread.T
            cov[r * p:(r + 1) * p, s * p:(s + 1) * p] = block
            cov[s * p:(s + 1) * p, r * p:(r + 1) * p] = block.T
    cov = (cov + cov.T) / 2  # exact symmetry: the diagonal blocks carry rounding asymmetry
    kappa = estimates[0].variance_factor  # one mask for every rotation: the TDI channels share their gaps
    return cov * kappa if kappa != 1.0 else cov


def combine_joint(
    estimates: list[LinearEstimate], smooth_bins: int = 64, rcond: float = JOINT_RCOND,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Joint (GLS) estimate over rotations that share one noise realisation.

    With the stack :math:`\hat\Theta = (\hat\theta_1; \dots; \hat\theta_R)`, its covariance C
    (:func:`stacked_covariance`) and :math:`H = (I; \dots; I)`:
    :math:`\hat\theta = (H^\top C^{+} H)^{-1} H^\top C^{+}\hat\Theta`, covariance
    :math:`(H^\top C^{+} H)^{-1}`. Strongly correlated rotations make C nearly singular, hence
    the pseudo-inverse: C is first scaled to unit diagonal (a correlation matrix, so the cut is
    unit-free) and eigenvalues below ``rcond`` times the largest are dropped. The default 1e-10
    only removes numerically null directions (eigenvalue rounding is ~Rp·eps): exactly shared
    noise carries no extra information and must be dropped, not amplified. It is not a
    statistical regularisation — small but resolved eigenvalues are kept, and they are where
    the gain over a single rotation comes from; raise ``rcond`` if C is poorly estimated.

    The rotations must be fitted on the same time samples (same window after the edge cut):
    the cross-periodogram pairs sample t of one residual with sample t of the other. Equal n
    is checked; the alignment cannot be.

    Returns ``(theta, covariance, stacked_covariance)``.
    """
    _check_rotations(estimates)
    c = stacked_covariance(estimates, smooth_bins)
    theta, cov = combine_stacked([e.estimate for e in estimates], c, rcond)
    return theta, cov, c


def combine_stacked(estimates: list[np.ndarray], stacked: np.ndarray, rcond: float = JOINT_RCOND
                    ) -> tuple[np.ndarray, np.ndarray]:
    r"""The GLS step of :func:`combine_joint` for given vectors and stacked covariance C (Rp, Rp):
    :math:`(H^\top C^{+} H)^{-1} H^\top C^{+}\Theta`, and its covariance. Linear in the vectors,
    so it also combines expectations of the per-rotation estimates with the same weights."""
    r, p = len(estimates), estimates[0].size if estimates else 0
    if not r or stacked.shape != (r * p, r * p):
        raise ValueError(f"combine_stacked: {r} vectors of {p} need a ({r * p}, {r * p}) stacked covariance, "
                         f"got {stacked.shape}")
    c_inv = _scaled_pinvh(stacked, rcond, "the stacked covariance C")
    stack = np.concatenate(estimates)
    # H^T C^+ H and H^T C^+ stack: sums of blocks
    info = c_inv.reshape(r, p, r, p).sum(axis=(0, 2))
    cov = _scaled_pinvh((info + info.T) / 2, rcond,
                        f"the joint information H^T C^+ H (is rcond = {rcond:g} below the rounding level?)")
    theta = cov @ (c_inv @ stack).reshape(r, p).sum(axis=0)
    return theta, cov
