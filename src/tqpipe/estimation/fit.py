"""Least squares and the other linear estimators of the TTL parameters, with their covariances."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from .. import gaps
from .band import _check_finite, check_band, edge_cut, prepare
from .estimators import time_domain
from .linear import _ls_core
from .spectral import CovarianceSigmas, _fisher_covariance, _spectral_meat, residual_psd_bins, row_spectra

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class FitResult(CovarianceSigmas):
    """Outcome of one least-squares fit."""

    estimate: np.ndarray  # (p,)
    covariance: np.ndarray  # (p, p), sandwich with the residual spectrum
    naive_covariance: np.ndarray  # (p, p), white-residual formula
    fisher_covariance: np.ndarray  # (p, p), Cramér–Rao with the residual spectrum
    condition_number: float
    residual_rms: float
    signal_rms: float  # rms of the fitted TTL model in the band
    n_samples: int


def fisher_covariance(est: "LinearEstimate", fs: float, band: tuple[float, float], smooth_bins: int = 64
                      ) -> np.ndarray:
    """Cramér–Rao bound of a least-squares :class:`LinearEstimate` (its basis is the regressors)."""
    if not time_domain(est.method).regressor_basis:
        raise ValueError(f"fisher_covariance needs the regressors as basis (method 'ls' or 'corrected'), "
                         f"got {est.method!r}")
    fisher = _fisher_covariance(est.basis_spectrum, est.residual_power(smooth_bins), est.n_samples, fs,
                                check_band(band, fs))
    return fisher * est.variance_factor if est.variance_factor != 1.0 else fisher


def fit(
    data: np.ndarray,
    regressors: np.ndarray,
    fs: float,
    band: tuple[float, float],
    edge: float | None = None,
    filter_order: int = 8,
    smooth_bins: int = 64,
    prefiltered: bool = False,
) -> FitResult:
    """Band-passed least squares of ``data`` (n,) on ``regressors`` (p, n).

    ``prefiltered``: data and regressors already band-passed (the caller shares one filtering
    between fits); the ``edge`` cut (default: the band-pass's settling time, as
    :func:`prepare`) is applied in either case. Data with gaps: :func:`prepare` with ``valid``
    and :func:`linear_estimate` with ``weights``.
    """
    y, a = (edge_cut if prefiltered else prepare)(data, regressors, fs, band, edge, filter_order)
    lo, hi = check_band(band, fs)
    n, p = y.size, a.shape[0]

    core = _ls_core(y, a)
    theta, resid, ata_inv = core.theta, core.resid, core.ata_inv
    dof = max(n - p, 1)
    naive = ata_inv * (resid @ resid / dof)

    # frequency-domain sandwich: A^T Σ A = (1/n) Σ_k A_k^* A_k^T |R_k|^2 / n (two-sided sum)
    power = residual_psd_bins(resid, smooth_bins) / n
    spec = row_spectra(a)  # (p, n//2+1)
    meat = _spectral_meat(spec, spec, power, n)
    cov = ata_inv @ meat @ ata_inv

    fisher_cov = _fisher_covariance(spec, power, n, fs, (lo, hi))
    model = y - resid
    return FitResult(theta, cov, naive, fisher_cov, core.condition_number, float(np.sqrt(resid @ resid / n)),
                     float(np.sqrt(model @ model / n)), n)


# ----------------------------------------------------------------------------- linear estimators

#: default relative eigenvalue cut-off of the pseudo-inverse in :func:`combine_joint`
JOINT_RCOND = 1e-10


@dataclass(frozen=True)
class LinearEstimate:
    r"""A linear estimate :math:`\hat\theta = M^\top y` with what its covariance needs.

    :math:`M^\top = B\,X` with the p×p ``bread`` B (parameter units) and the basis X (p, n):
    the regressors for ``ls`` and ``corrected``, the instruments for ``iv``. Only the rFFT of
    X is kept (``basis_spectrum``), so the sandwich :math:`M^\top\Sigma M = B\,X^\top\Sigma X\,B^\top`
    costs O(p² n) and needs nothing n×n.
    """

    estimate: np.ndarray  # (p,)
    residual: np.ndarray  # (n,), y - a^T theta
    bread: np.ndarray  # (p, p)
    basis_spectrum: np.ndarray  # (p, n//2+1) complex, rfft of the basis rows (row_spectra)
    condition_number: float  # of the unit-column design a^T
    normal_condition: float  # of the scaled p×p matrix actually inverted
    n_samples: int
    method: str
    #: κ of the gap mask the inputs carry (:func:`tqpipe.gaps.variance_factor`; 1: none)
    variance_factor: float = 1.0

    #: what :meth:`residual_power` and :meth:`sandwich` computed, per ``smooth_bins``: the
    #: covariance, the joint combination and the Fisher matrix ask for the same ones
    _computed: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def residual_power(self, smooth_bins: int = 64) -> np.ndarray:
        """The smoothed residual periodogram over n, :math:`S_k` of the sandwich (rFFT bins)."""
        key = ("power", smooth_bins)
        if key not in self._computed:
            self._computed[key] = residual_psd_bins(self.residual, smooth_bins) / self.n_samples
        return self._computed[key]

    def sandwich(self, smooth_bins: int = 64) -> np.ndarray:
        r""":math:`M^\top\Sigma M` with :math:`\Sigma` from the smoothed residual periodogram, without
        the gap mask's κ (the diagonal block of :func:`tqpipe.estimation.stacked_covariance`)."""
        key = ("sandwich", smooth_bins)
        if key not in self._computed:
            meat = _spectral_meat(self.basis_spectrum, self.basis_spectrum, self.residual_power(smooth_bins),
                                  self.n_samples)
            self._computed[key] = self.bread @ meat @ self.bread.T
        return self._computed[key]

    def covariance(self, smooth_bins: int = 64) -> np.ndarray:
        r"""Sandwich :math:`M^\top\Sigma M` with :math:`\Sigma` from the smoothed residual periodogram
        (times the gap mask's κ)."""
        cov = self.sandwich(smooth_bins)
        return cov * self.variance_factor if self.variance_factor != 1.0 else cov.copy()

    def sigma(self, smooth_bins: int = 64) -> np.ndarray:
        return np.sqrt(np.diag(self.covariance(smooth_bins)))


def linear_estimate(
    y: np.ndarray,
    a: np.ndarray,
    method: str = "ls",
    noise_gram: np.ndarray | None = None,
    instruments: np.ndarray | None = None,
    weights: np.ndarray | None = None,
    shared: dict | None = None,
) -> LinearEstimate:
    r"""Linear estimate of θ in :math:`y = A_\mathrm{true}^\top\theta + n` from measured regressors ``a``.

    ``y`` (n,) and ``a`` (p, n) are already band-passed and edge-cut (:func:`prepare`);
    :math:`a = A_\mathrm{true} + E` with regressor (DWS sensing) noise E. Rows of ``a`` are
    scaled to unit norm before any factorisation; the condition number of that scaled design is
    reported. With A the n×p design :math:`a^\top`:

    * ``"ls"``: :math:`M = A(A^\top A)^{-1}` (SVD, identical to :func:`fit`). Biased towards
      zero by :math:`(A^\top A)^{-1}G\theta` to first order, :math:`G = E[E^\top E]`;
    * ``"corrected"``: :math:`\hat\theta = (A^\top A - G)^{-1}A^\top y` with ``noise_gram``
      G (p, p) :math:`= E[A^\top E]`, the expected product of the measured regressors with
      their noise in the same filtered, edge-cut space (e.g. from an independent simulated
      sensing-noise realisation propagated like the regressors). :math:`E[A^\top y] =
      (A^\top A - E[A^\top E])\theta`, so this removes the errors-in-variables bias; G is
      :math:`E[E^\top E]` for noise alone and non-symmetric when a control loop feeds the
      noise into the true angles. Requires the symmetric part of :math:`A^\top A - G`
      positive definite;
    * ``"iv"``: instrumental variables :math:`\hat\theta = (Z A)^{-1} Z y`, :math:`M^\top =
      (Z A)^{-1} Z`, with ``instruments`` Z (p, n) shaped like ``a``: regressors built from an
      independent measurement of the same angles (correlated with :math:`A_\mathrm{true}`, not
      with E).

    ``noise_gram`` and ``instruments`` are ignored by the methods that do not use them (so one
    call signature serves a loop over methods). ``weights`` (n,): the gap mask ``y`` and ``a``
    carry (:func:`tqpipe.estimation.band.fit_weights`); the covariances are scaled by its κ.
    ``shared``: a dict the caller passes with every method fitted to the same ``y``, ``a`` and
    ``instruments``; the SVD of the design and the basis spectra are computed once into it
    (the same numbers as computing them per method).

    The covariance (:meth:`LinearEstimate.covariance`) treats M as fixed. For ``"corrected"``
    that leaves out the scatter of :math:`E^\top E - G` and of the estimated G itself (second
    order in E, not negligible at noise-to-signal ~0.3), so its σ is somewhat optimistic.
    """
    y = np.asarray(y, dtype=float)
    a = np.asarray(a, dtype=float)
    if y.ndim != 1 or a.ndim != 2 or a.shape[1] != y.shape[0]:
        raise ValueError(f"y must be (n,) and a (p, n); got y {y.shape} and a {a.shape}")
    n, p = y.size, a.shape[0]
    if n <= p:
        raise ValueError(f"a: {p} parameters need more than {n} samples")
    estimator = time_domain(method)
    shared = {} if shared is None else shared
    if "core" not in shared:
        _check_finite("y", y)
        _check_finite("a", a)
        shared["core"] = _ls_core(y, a)  # scaled SVD; also gives the design condition number for every method
    core = shared["core"]
    theta, bread, basis, normal_cond = estimator.fit(core, y, a, {"noise_gram": noise_gram, "instruments": instruments})
    resid = y - a.T @ theta
    kappa = 1.0 if weights is None else gaps.variance_factor(weights)
    key = "regressors" if estimator.regressor_basis else "instruments"  # what the basis is
    if key not in shared:
        shared[key] = row_spectra(basis)
    return LinearEstimate(theta, resid, bread, shared[key], core.condition_number, float(normal_cond), n, method,
                          kappa)


