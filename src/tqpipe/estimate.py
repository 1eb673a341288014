r"""Least-squares estimation of the TTL coupling parameters (``docs/estimation.md``).

Model in a null channel :math:`y(t) = \sum_p \theta_p\, r_p(t) + n(t)` with the 48
regressors :math:`r_p` (measured DWS angles, and the same angles times :math:`t - t_0`,
propagated through the channel as RX or TX contributions) and noise :math:`n`.

Procedure:

1. the same zero-phase band-pass (Butterworth, ``sosfiltfilt``) on data and regressors,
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
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import fft as sp_fft
from scipy import linalg, signal

from .spectra import fast_length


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


def bandpass(x: np.ndarray, fs: float, band: tuple[float, float], order: int = 8, pad: int | None = None
             ) -> np.ndarray:
    """Zero-phase Butterworth band-pass along the last axis (``order`` per pass), the series
    extended by ``pad`` samples of odd reflection at both ends (scipy's short default if None)."""
    lo, hi = check_band(band, fs)
    sos = signal.butter(order, [lo, hi], btype="bandpass", fs=fs, output="sos")
    if pad is None:
        return signal.sosfiltfilt(sos, x, axis=-1)
    return signal.sosfiltfilt(sos, x, axis=-1, padtype="odd", padlen=min(int(pad), np.shape(x)[-1] - 1))


@lru_cache(maxsize=64)
def filter_edge(fs: float, band: tuple[float, float], order: int, tolerance: float) -> float:
    """Settling time (s) of :func:`bandpass`: the largest lag at which its (symmetric) impulse
    response exceeds ``tolerance`` times its peak."""
    lo, hi = check_band(band, fs)
    if not 0 < tolerance < 1:
        raise ValueError(f"edge tolerance must be in (0, 1), got {tolerance!r}")
    sos = signal.butter(order, [lo, hi], btype="bandpass", fs=fs, output="sos")
    half = int(np.ceil(20.0 / lo * fs))
    while True:
        x = np.zeros(2 * half + 1)
        x[half] = 1.0
        h = signal.sosfilt(sos, signal.sosfilt(sos, x)[::-1])[::-1]
        above = np.flatnonzero(np.abs(h) > tolerance * np.abs(h).max())
        if above[-1] < 2 * half - 1:
            return float(above[-1] - half) / fs
        if half > 2**24:  # ~40 days at 5 Hz: no band-pass of a sane tolerance rings that long
            raise ValueError(f"the band-pass {band} Hz does not settle to {tolerance!r} within {half / fs:g} s")
        half *= 2


def _check_finite(name: str, x: np.ndarray) -> None:
    if not np.all(np.isfinite(x)):
        bad = np.argwhere(~np.isfinite(np.atleast_2d(x)))[0]
        raise ValueError(f"{name} contains NaN or inf (first at index {tuple(int(i) for i in bad)})")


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


def _spectral_meat(spec_left: np.ndarray, spec_right: np.ndarray, power: np.ndarray, n: int) -> np.ndarray:
    r"""Frequency-domain :math:`X^\top \Sigma Z` for stationary (cross-)covariance :math:`\Sigma`.

    ``spec_left`` (p, m) and ``spec_right`` (q, m) are rFFTs of the rows of X and Z;
    ``power`` (m,) is :math:`S_k = \langle R^{(l)}_k R^{(r)*}_k\rangle / n`, real for an auto
    spectrum, complex for a cross spectrum. With :math:`\Sigma_{tu} = c(t-u)` (circulant
    approximation) :math:`X^\top\Sigma Z = \frac1n\sum_k X_k^* S_k Z_k^\top` over all n bins;
    bins k and −k are complex conjugates for real inputs, hence the real part of the weighted
    one-sided sum (written here in its conjugate, equal-real-part form
    :math:`\sum_k X_k S_k^* Z_k^{*\top}`).
    """
    weights = _two_sided_weights(spec_left.shape[1], n)
    w = weights * (np.conj(power) if np.iscomplexobj(power) else power)
    # Re[(X w) Z^H] in real arithmetic: two or four real GEMMs, much faster than the complex
    # product with a conjugated transpose
    # contiguous copies: the real/imag views of a complex array have stride 2, which numpy's
    # matmul cannot hand to BLAS (it then falls back to a loop ~10x slower)
    xr, xi = np.ascontiguousarray(spec_left.real), np.ascontiguousarray(spec_left.imag)
    if spec_right is spec_left:
        zr, zi = xr, xi
    else:
        zr, zi = np.ascontiguousarray(spec_right.real), np.ascontiguousarray(spec_right.imag)
    if np.iscomplexobj(w):
        wr, wi = w.real, w.imag
        return ((xr * wr - xi * wi) @ zr.T + (xr * wi + xi * wr) @ zi.T) / n
    return ((xr * w) @ zr.T + (xi * w) @ zi.T) / n


def prepare(
    data: np.ndarray,
    regressors: np.ndarray,
    fs: float,
    band: tuple[float, float],
    edge: float | None = None,
    filter_order: int = 8,
    prefiltered: bool = False,
    edge_tolerance: float = 1e-6,
) -> tuple[np.ndarray, np.ndarray]:
    """Validated, band-passed (unless ``prefiltered``) and edge-cut ``(y, a)`` as ``fit`` uses them.

    ``edge`` (s) defaults to the band's settling time :func:`filter_edge` at ``edge_tolerance``.

    These are the inputs of :func:`linear_estimate`; instruments (or a simulated regressor-noise
    realisation for the noise Gram matrix) go through the same call, ``prepare(data, z, ...)[1]``.
    """
    y = np.asarray(data, dtype=float)
    a = np.asarray(regressors, dtype=float)
    if y.ndim != 1 or a.ndim != 2 or a.shape[1] != y.shape[0]:
        raise ValueError(f"data must be (n,) and regressors (p, n); got {y.shape} and {a.shape}")
    _check_finite("data", y)
    _check_finite("regressors", a)
    lo, hi = check_band(band, fs)
    if edge is None:
        edge = filter_edge(float(fs), (lo, hi), int(filter_order), float(edge_tolerance))
    cut = int(np.ceil(edge * fs))
    if not prefiltered:
        y = bandpass(y, fs, (lo, hi), filter_order, pad=cut)
        a = bandpass(a, fs, (lo, hi), filter_order, pad=cut)
    if 2 * cut >= y.size - a.shape[0]:
        raise ValueError(f"edge = {edge} s leaves too few samples ({y.size} in all) for {a.shape[0]} parameters")
    # the covariance works on FFTs of the fit window: shorten it by a few samples (~0.1 %) to a
    # length with small prime factors, which is up to ~6x faster to transform
    stop = cut + fast_length(y.size - 2 * cut)
    return y[cut: stop], a[:, cut: stop]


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


def _fisher_covariance(spec: np.ndarray, power: np.ndarray, n: int, fs: float, band: tuple[float, float]
                       ) -> np.ndarray:
    r"""Cramér–Rao covariance :math:`F^{-1}`, :math:`F = \sum_k \hat r_k^* \hat r_k^\top / S_n(f_k)`
    over the pass band's Fourier bins (regressor rFFTs ``spec``, residual power per bin)."""
    weights = _two_sided_weights(spec.shape[1], n)
    f = sp_fft.rfftfreq(n, 1 / fs)
    inband = (f >= band[0]) & (f <= band[1]) & (power > 0)
    sr, si, w = spec.real[:, inband], spec.imag[:, inband], weights[inband] / power[inband]  # fancy index: copies
    fisher = ((sr * w) @ sr.T + (si * w) @ si.T) / n
    return _scaled_pinvh(fisher, JOINT_RCOND, "Fisher matrix")


def fisher_covariance(est: "LinearEstimate", fs: float, band: tuple[float, float], smooth_bins: int = 64
                      ) -> np.ndarray:
    """Cramér–Rao bound of a least-squares :class:`LinearEstimate` (its basis is the regressors)."""
    if est.method == "iv":
        raise ValueError("fisher_covariance needs the regressors as basis (method 'ls' or 'corrected'), got 'iv'")
    power = residual_psd_bins(est.residual, smooth_bins) / est.n_samples
    return _fisher_covariance(est.basis_spectrum, power, est.n_samples, fs, check_band(band, fs))


def fit(
    data: np.ndarray,
    regressors: np.ndarray,
    fs: float,
    band: tuple[float, float],
    edge: float | None = None,
    filter_order: int = 8,
    smooth_bins: int = 64,
    prefiltered: bool = False,
    edge_tolerance: float = 1e-6,
) -> FitResult:
    """Band-passed least squares of ``data`` (n,) on ``regressors`` (p, n).

    ``prefiltered``: data and regressors already band-passed (the caller shares one filtering
    between fits); the ``edge`` cut is applied in either case.
    """
    y, a = prepare(data, regressors, fs, band, edge, filter_order, prefiltered, edge_tolerance)
    lo, hi = check_band(band, fs)
    n, p = y.size, a.shape[0]

    core = _ls_core(y, a)
    theta, resid, ata_inv = core.theta, core.resid, core.ata_inv
    dof = max(n - p, 1)
    naive = ata_inv * (resid @ resid / dof)

    # frequency-domain sandwich: A^T Σ A = (1/n) Σ_k A_k^* A_k^T |R_k|^2 / n (two-sided sum)
    power = residual_psd_bins(resid, smooth_bins) / n
    spec = sp_fft.rfft(a, axis=1)  # (p, n//2+1)
    meat = _spectral_meat(spec, spec, power, n)
    cov = ata_inv @ meat @ ata_inv

    fisher_cov = _fisher_covariance(spec, power, n, fs, (lo, hi))
    model = y - resid
    return FitResult(theta, cov, naive, fisher_cov, core.condition_number, float(np.sqrt(resid @ resid / n)),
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
    # scaled pseudo-inverses: constants and drifts differ by ~1e10 in variance, and an unscaled
    # cut-off would drop the drift directions
    for k, (theta, cov) in enumerate(zip(estimates, covariances)):
        inv = _scaled_pinvh(cov, JOINT_RCOND, f"covariance {k}")
        info += inv
        weighted += inv @ theta
    cov = _scaled_pinvh(info, JOINT_RCOND, "summed information")
    return cov @ weighted, cov


# ----------------------------------------------------------------------------- linear estimators

#: methods of :func:`linear_estimate`
METHODS = ("ls", "corrected", "iv")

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
    basis_spectrum: np.ndarray  # (p, n//2+1), rfft of the basis rows
    condition_number: float  # of the unit-column design a^T
    normal_condition: float  # of the scaled p×p matrix actually inverted
    n_samples: int
    method: str

    def covariance(self, smooth_bins: int = 64) -> np.ndarray:
        r"""Sandwich :math:`M^\top\Sigma M` with :math:`\Sigma` from the smoothed residual periodogram."""
        power = residual_psd_bins(self.residual, smooth_bins) / self.n_samples
        meat = _spectral_meat(self.basis_spectrum, self.basis_spectrum, power, self.n_samples)
        return self.bread @ meat @ self.bread.T

    def sigma(self, smooth_bins: int = 64) -> np.ndarray:
        return np.sqrt(np.diag(self.covariance(smooth_bins)))

    @property
    def transfer_spectrum(self) -> np.ndarray:
        """rFFT of the rows of :math:`M^\\top` (p, n//2+1); O(p² n) to form."""
        return self.bread @ self.basis_spectrum


def _inverse_by_svd(mat: np.ndarray, what: str, argument: str) -> tuple[np.ndarray, float]:
    """Inverse of a small, already scaled square matrix by SVD, with its condition number."""
    u, s, vt = linalg.svd(mat)
    if not s[-1] > s[0] * mat.shape[0] * np.finfo(float).eps:
        raise ValueError(f"{argument}: {what} is singular (condition number {s[0] / s[-1] if s[-1] else np.inf:.3g})")
    return (vt.T / s) @ u.T, float(s[0] / s[-1])


def linear_estimate(
    y: np.ndarray,
    a: np.ndarray,
    method: str = "ls",
    noise_gram: np.ndarray | None = None,
    instruments: np.ndarray | None = None,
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
    call signature serves a loop over methods).

    The covariance (:meth:`LinearEstimate.covariance`) treats M as fixed. For ``"corrected"``
    that leaves out the scatter of :math:`E^\top E - G` and of the estimated G itself (second
    order in E, not negligible at noise-to-signal ~0.3), so its σ is somewhat optimistic.
    """
    y = np.asarray(y, dtype=float)
    a = np.asarray(a, dtype=float)
    if y.ndim != 1 or a.ndim != 2 or a.shape[1] != y.shape[0]:
        raise ValueError(f"y must be (n,) and a (p, n); got y {y.shape} and a {a.shape}")
    _check_finite("y", y)
    _check_finite("a", a)
    n, p = y.size, a.shape[0]
    if n <= p:
        raise ValueError(f"a: {p} parameters need more than {n} samples")
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")

    core = _ls_core(y, a)  # scaled SVD; also gives the design condition number for every method
    scale = core.scale
    if method == "ls":
        theta, bread, basis, normal_cond = core.theta, core.ata_inv, a, core.condition_number**2
    elif method == "corrected":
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
        bread, basis = normal_inv / np.outer(scale, scale), a
    else:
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
        bread, basis = k_inv / np.outer(scale, z_scale), z
    resid = y - a.T @ theta
    return LinearEstimate(theta, resid, bread, sp_fft.rfft(basis, axis=1), core.condition_number,
                          float(normal_cond), n, method)


def _check_rotations(estimates: list[LinearEstimate]) -> tuple[int, int]:
    if not estimates or not all(isinstance(e, LinearEstimate) for e in estimates):
        raise ValueError("estimates must be a non-empty list of LinearEstimate")
    ns = {e.n_samples for e in estimates}
    ps = {e.estimate.size for e in estimates}
    if len(ns) != 1:
        raise ValueError(f"estimates: all rotations must have the same number of samples, got {sorted(ns)}")
    if len(ps) != 1:
        raise ValueError(f"estimates: all rotations must have the same number of parameters, got {sorted(ps)}")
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
            if r == s:  # the auto case exactly as LinearEstimate.covariance
                power = residual_psd_bins(er.residual, smooth_bins) / n
            else:
                power = _smooth_bins(spectra[r] * spectra[s].conj(), smooth_bins) / n
            block = er.bread @ _spectral_meat(er.basis_spectrum, es.basis_spectrum, power, n) @ es.bread.T
            cov[r * p:(r + 1) * p, s * p:(s + 1) * p] = block
            cov[s * p:(s + 1) * p, r * p:(r + 1) * p] = block.T
    return (cov + cov.T) / 2  # exact symmetry: the diagonal blocks carry rounding asymmetry


def _scaled_pinvh(mat: np.ndarray, rcond: float, what: str) -> np.ndarray:
    """Pseudo-inverse after scaling to unit diagonal, so ``rcond`` does not depend on parameter units."""
    diag = np.diag(mat)
    if not np.all(diag > 0):
        raise ValueError(f"{what} has non-positive diagonal element(s) {np.flatnonzero(~(diag > 0)).tolist()}")
    d = np.sqrt(diag)
    return linalg.pinvh(mat / np.outer(d, d), rtol=rcond) / np.outer(d, d)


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
    _, p = _check_rotations(estimates)
    c = stacked_covariance(estimates, smooth_bins)
    c_inv = _scaled_pinvh(c, rcond, "the stacked covariance C")
    stack = np.concatenate([e.estimate for e in estimates])
    # H^T C^+ H and H^T C^+ stack: sums of blocks
    r = len(estimates)
    info = c_inv.reshape(r, p, r, p).sum(axis=(0, 2))
    cov = _scaled_pinvh((info + info.T) / 2, rcond,
                        f"the joint information H^T C^+ H (is rcond = {rcond:g} below the rounding level?)")
    theta = cov @ (c_inv @ stack).reshape(r, p).sum(axis=0)
    return theta, cov, c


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
                     fs: float, order: int = 31, weights: np.ndarray | None = None,
                     prefilter=None) -> tuple[np.ndarray, slice]:
    r"""The 48 TTL regressors of ``combination`` (an η-level TDI combination), shape (48, n_valid).

    A parameter (MOSA m, direction N, angle α, term τ) multiplies the signal
    :math:`s = \alpha_m\,(t-t_0)^{\tau}` (τ = 0 constant, 1 drift). An RX signal of MOSA ij
    enters :math:`\eta_{ij}` and meets only :math:`P_{ij}`; a TX signal of MOSA ji enters
    :math:`\eta_{ij}` after :math:`D_{ij}` and meets :math:`P_{ij}D_{ij}`. All signals go
    through the channel's chains in one pass. ``delays`` is a DelayModel (or ltt array) with
    the delays the data TDI used.

    ``eta``/``phi`` may carry a leading axis of S angle sets (S, 6, n) — e.g. measured, true
    and redundant readouts — which share the interpolation weights; the result is then
    (S, 48, n_valid). With ``weights`` (48,) or (K, 48) the models :math:`\sum_p w_p r_p` are
    returned instead, (1, n_valid) or (K, n_valid): TDI is linear, so each η polynomial meets
    one weighted signal per model (the TTL estimate in a channel).

    ``prefilter`` (a :class:`tqpipe.phasemeter.PhasemeterFilter`) is the phasemeter's
    anti-aliasing filter: the measurements carry it, so each signal :math:`\alpha (t-t_0)^\tau`
    passes it before the channel (it loses ``half_length`` samples at each end; the returned
    slice still indexes the input grid).
    """
    from .labels import MOSAS, reverse
    from .tdi.evaluate import apply_regressors, as_delay_model

    eta = np.asarray(eta, dtype=float)
    phi = np.asarray(phi, dtype=float)
    single_set = eta.ndim == 2
    eta, phi = (eta[None], phi[None]) if single_set else (eta, phi)
    n = eta.shape[-1]
    for name, arr in (("eta", eta), ("phi", phi)):
        if arr.ndim != 3 or arr.shape[1:] != (len(MOSAS), n) or arr.shape[0] != eta.shape[0]:
            raise ValueError(f"DWS {name} angles must be (6, n) or (S, 6, n), got {arr.shape}")
        _check_finite(f"DWS {name} angles", arr)
    n_sets = eta.shape[0]
    dm = as_delay_model(delays, fs)
    lost = 0
    if prefilter is not None:
        lost = prefilter.half_length
        if n <= 2 * lost:
            raise ValueError(f"{n} samples are too few for the phasemeter filter ({2 * lost + 1} taps)")
        dm = dm.sliced(slice(lost, n - lost))
    index = {m: k for k, m in enumerate(MOSAS)}

    n_par = len(parameter_names())
    if weights is not None:
        weights = np.asarray(weights, dtype=float)
        one_model = weights.ndim == 1
        weights = weights[None] if one_model else weights
        if weights.ndim != 2 or weights.shape[1] != n_par or n_sets != 1:
            raise ValueError(f"weights must have shape ({n_par},) or (K, {n_par}) with one angle set, "
                             f"got {weights.shape} and {n_sets} set(s)")

    def signals(m: str, direction: str) -> np.ndarray:
        k = index[m]
        e, f = eta[:, k], phi[:, k]
        s = np.stack([e, e * dt, f, f * dt], axis=1)  # (S, 4 (angle, term), n)
        if weights is None:
            s = s.reshape(4 * n_sets, n)
        else:
            base = (k * 2 + DIRECTIONS.index(direction)) * 4
            s = weights[:, base: base + 4] @ s[0]  # (K, n)
        return s if prefilter is None else prefilter.apply(s)

    # one pass over the union of the channel's chains (one cached plan, one kernel per chain)
    rx = {ij: signals(ij, "rx") for ij in MOSAS if f"eta_{ij}" in combination.measurements}
    tx = {reverse(ij): signals(reverse(ij), "tx") for ij in rx}
    if not rx:
        raise ValueError(f"{combination.name}: no eta_ij measurement in the combination")
    vals, valid = apply_regressors(combination, rx, tx, dm, fs, order)
    valid = slice(valid.start + lost, valid.stop + lost)
    if weights is not None:
        total = np.sum(list(vals.values()), axis=0)
        return total, valid
    out = np.zeros((n_sets, n_par, valid.stop - valid.start))
    for name, v in vals.items():
        direction, m = name.split("_")
        base = (index[m] * 2 + DIRECTIONS.index(direction)) * 4
        out[:, base: base + 4] = v.reshape(n_sets, 4, -1)
    return (out[0] if single_set else out), valid
