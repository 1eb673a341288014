r"""The time-domain linear estimators as matrices from one SVD: ``ls``, ``corrected``, ``iv``.

Each fit turns the shared SVD of the unit-column design (:func:`_ls_core`) into
:math:`\hat\theta = M^\top y` with :math:`M^\top = B\,X` (the bread B and the basis X), which is
all the sandwich covariance, the rotation combinations and the subtraction need
(:class:`tqpipe.estimation.fit.LinearEstimate`). The estimators' table
(:mod:`tqpipe.estimation.estimators`) names them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg

from .band import _check_finite


def _row_scale(a: np.ndarray, name: str = "regressor") -> np.ndarray:
    """Row norms for unit-norm column scaling of the design; zero rows are an error."""
    scale = np.linalg.norm(a, axis=1)
    if np.any(scale == 0):
        raise ValueError(f"{name}(s) {np.flatnonzero(scale == 0).tolist()} are identically zero in the band")
    return scale


#: condition number of the scaled design up to which least squares uses its normal equations
GRAM_MAX_CONDITION = 1.0e4


@dataclass(frozen=True)
class _LSCore:
    scale: np.ndarray  # (p,) row norms of a
    design: np.ndarray  # (n, p) unit columns
    s: np.ndarray  # singular values of design
    vt: np.ndarray
    theta: np.ndarray  # parameter units
    resid: np.ndarray
    ata_inv: np.ndarray  # (A^T A)^{-1}, parameter units

    @property
    def condition_number(self) -> float:
        return float(self.s[0] / self.s[-1])


def _ls_core(y: np.ndarray, a: np.ndarray) -> _LSCore:
    """Least squares by SVD of the unit-column design (shared by ``fit`` and ``linear_estimate``)."""
    scale = _row_scale(a)
    design = (a / scale[:, None]).T  # (n, p), unit columns
    # Normal equations of the unit-column design (one GEMM, ~10x cheaper than a tall SVD):
    # their rounding error grows as cond², harmless below GRAM_MAX_CONDITION; beyond it the
    # SVD of the design itself is used.
    lam, v = linalg.eigh(design.T @ design)
    if lam[0] > 0 and lam[-1] / lam[0] < GRAM_MAX_CONDITION**2:
        s, vt = np.sqrt(lam[::-1]), v[:, ::-1].T
        theta_scaled = vt.T @ ((vt @ (design.T @ y)) / s**2)
    else:
        u, s, vt = linalg.svd(design, full_matrices=False, lapack_driver="gesdd")
        theta_scaled = vt.T @ ((u.T @ y) / s)
    theta = theta_scaled / scale
    resid = y - design @ theta_scaled
    # (A^T A)^{-1} in parameter units
    v_over_s2 = vt.T / s**2
    ata_inv = (v_over_s2 @ vt) / np.outer(scale, scale)
    return _LSCore(scale, design, s, vt, theta, resid, ata_inv)


def _inverse_by_svd(mat: np.ndarray, what: str, argument: str) -> tuple[np.ndarray, float]:
    """Inverse of a small, already scaled square matrix by SVD, with its condition number."""
    u, s, vt = linalg.svd(mat)
    if not s[-1] > s[0] * mat.shape[0] * np.finfo(float).eps:
        raise ValueError(f"{argument}: {what} is singular (condition number {s[0] / s[-1] if s[-1] else np.inf:.3g})")
    return (vt.T / s) @ u.T, float(s[0] / s[-1])


#: what a time-domain fit returns: θ, the bread B, the basis X of :math:`M^\top = B X` and the
#: condition number of the scaled matrix it inverted
MatrixFit = tuple[np.ndarray, np.ndarray, np.ndarray, float]


def least_squares_matrix(core: _LSCore, y: np.ndarray, a: np.ndarray, inputs: dict) -> MatrixFit:
    r"""``ls``: :math:`M = A(A^\top A)^{-1}` from the SVD already taken."""
    return core.theta, core.ata_inv, a, core.condition_number**2


def corrected_matrix(core: _LSCore, y: np.ndarray, a: np.ndarray, inputs: dict) -> MatrixFit:
    r"""``corrected``: :math:`(A^\top A - G)^{-1}A^\top y` with ``inputs["noise_gram"]`` G."""
    p, scale, noise_gram = a.shape[0], core.scale, inputs.get("noise_gram")
    if noise_gram is None:
        raise ValueError("noise_gram (p, p) is required for method='corrected'")
    g = np.asarray(noise_gram, dtype=float)
    if g.shape != (p, p):
        raise ValueError(f"noise_gram must be ({p}, {p}) for {p} regressors, got {g.shape}")
    _check_finite("noise_gram", g)
    g_scaled = g / np.outer(scale, scale)
    normal = (core.vt.T * core.s**2) @ core.vt - g_scaled  # scaled A^T A - G
    # G = E[A^T E] is symmetric for sensing noise alone (E^T E) and not when the loop feeds
    # the noise into the true angles; the check is on the symmetric part either way
    w = linalg.eigvalsh((normal + normal.T) / 2)
    if not w[0] > w[-1] * p * np.finfo(float).eps:
        raise ValueError(
            "noise_gram: A^T A - G is not positive definite (smallest scaled eigenvalue "
            f"{w[0]:.3g}, largest {w[-1]:.3g}): the noise Gram matrix is as large as the signal "
            "in some direction of parameter space; the bias correction does not apply")
    normal_inv, normal_cond = _inverse_by_svd(normal, "A^T A - G", "noise_gram")
    theta = normal_inv @ (core.design.T @ y) / scale
    return theta, normal_inv / np.outer(scale, scale), a, normal_cond


def instrumental_matrix(core: _LSCore, y: np.ndarray, a: np.ndarray, inputs: dict) -> MatrixFit:
    r"""``iv``: :math:`(Z A)^{-1} Z y` with ``inputs["instruments"]`` Z shaped like ``a``."""
    instruments, scale = inputs.get("instruments"), core.scale
    if instruments is None:
        raise ValueError("instruments (p, n), shaped like a, are required for method='iv'")
    z = np.asarray(instruments, dtype=float)
    if z.shape != a.shape:
        raise ValueError(f"instruments must have the shape of a {a.shape}, got {z.shape}")
    _check_finite("instruments", z)
    z_scale = _row_scale(z, "instrument")
    z_unit = z / z_scale[:, None]
    # (Z A)^{-1} in scaled units; non-symmetric, so SVD rather than Cholesky
    k_inv, normal_cond = _inverse_by_svd(z_unit @ core.design, "the instrument-regressor cross "
                                         "product Z A (instruments uncorrelated with a?)", "instruments")
    theta = k_inv @ (z_unit @ y) / scale
    return theta, k_inv / np.outer(scale, z_scale), z, normal_cond
