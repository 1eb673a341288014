r"""TTL estimation numerics: regressors, band selection, linear estimators, rotation combinations, subtraction, self-checks.

Least-squares estimation of the TTL coupling parameters (``docs/estimation.md``).

Model in a null channel :math:`y(t) = \sum_p \theta_p\, r_p(t) + n(t)` with the 48
regressors :math:`r_p` (measured DWS angles, and the same angles times :math:`t - t_0`,
propagated through the channel as RX or TX contributions) and noise :math:`n`.
With ``estimation.model: quadratic`` 36 more regressors follow: the products
:math:`\eta^2, \varphi^2, \eta\varphi` of the measured angles per MOSA and direction (constant
coefficients), 84 parameters in all (:func:`parameter_names`).

Procedure:

1. the same zero-phase band-pass (Butterworth, forward-backward gain |H|², one FFT) on data and regressors,
   each series first extended at both ends by its odd reflection (no step, no kink for the
   filter to ring on); then ``edge`` seconds are discarded at both ends, where ``edge`` is
   the settling time of that band and order: the last lag at which the filter's impulse
   response exceeds ``edge_tolerance`` of its peak (:func:`filter_edge`; 1e-6 gives ~1030 s
   for 0.01-0.1 Hz and ~100 s for 0.1-1 Hz at order 8). A fixed cut shorter than that lets
   out-of-band content ring into the fit window;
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

Beyond plain LS (:func:`linear_estimate`, on band-passed, edge-cut inputs from :func:`prepare`),
every estimator is linear, :math:`\hat\theta = M^\top y`, so one frequency-domain sandwich
:math:`M^\top\Sigma M` serves all of them:

* errors in variables: the regressors are built from measured angles, :math:`A = A_\mathrm{true}
  + E`, and LS converges to :math:`(A_\mathrm{true}^\top A_\mathrm{true} + G)^{-1}
  A_\mathrm{true}^\top A_\mathrm{true}\,\theta` with :math:`G = E[E^\top E]`. The corrected
  estimator :math:`(A^\top A - G)^{-1}A^\top y` removes that with G from simulated sensing
  noise; instrumental variables :math:`(Z A)^{-1} Z y` with regressors Z from an independent
  DWS readout need no G;
* the three rotations of a null channel share one noise realisation: :func:`combine_joint`
  is the GLS of the stacked estimates with the cross-covariances :math:`M_r^\top\Sigma_{rs}M_s`
  from cross-periodograms of the residuals, where :func:`combine_ivw` (independence) would
  understate the error by up to :math:`\sqrt3`.

The frequency-domain estimator ``fd`` (:func:`fd_estimate`, :mod:`.frequency`) fits the raw,
tapered series of all rotations at once by GLS on the Whittle likelihood, weighting each
Fourier bin by the inverse of the residual cross-spectral matrix (iterated), with the same
errors-in-variables correction as ``corrected`` and its Fisher matrix as covariance.
"""

import lazy_loader as _lazy

# the names load with their module on first use: a figure, report or Monte Carlo job reads the
# estimators' table and the claims without importing fd, the band-passes and their scipy.signal
__getattr__, __dir__, __all__ = _lazy.attach(__name__, submodules=["band", "binwise", "bound", "combine", "eiv", "estimators", "fit", "frequency", "linear", "regressors", "selfcheck", "spectral", "subtract", "wiener"], submod_attrs={
    "band": ["bandpass", "check_band", "edge_cut", "filter_edge", "fit_weights", "prepare"],
    "combine": ["combine_ivw", "combine_ivw_estimates", "combine_joint", "combine_stacked", "stacked_covariance"],
    "frequency": ["FdEstimate", "FdOptions", "FdTransforms", "fd_estimate", "fd_fit", "fd_transforms", "fit_band"],
    "estimators": ["ESTIMATORS", "METHODS", "QUADRATIC_ESTIMATORS", "REGISTRY", "Estimator", "estimator"],
    "linear": ["GRAM_MAX_CONDITION"],
    "fit": ["FitResult", "LinearEstimate", "fisher_covariance", "fit", "linear_estimate"],
    "regressors": ["ANGLES", "DIRECTIONS", "MODELS", "TERMS", "FilteredAngles", "build_regressors", "channel_regressors", "check_model", "model_regressors", "parameter_names", "quadratic_regressors", "weighted_sum"],
    "spectral": ["JOINT_RCOND", "residual_psd_bins"],
})

# a function named as its module: bound now, or loading the module later would put the
# module under this name
from .fit import fit as _fit  # noqa: E402

fit = _fit
