r"""Self-checks of a fit: is the estimate one whose numbers can be trusted?

Seven checks, each a number and a bound (``estimation.self_checks``), computed for the
estimate that drives the subtraction:

``chi2``
    :math:`\chi^2/\mathrm{dof} = \frac1K\sum_{k\in\mathrm{band}} |R_k|^2 / \hat S_k`, the fit
    residual's periodogram over the smoothed periodogram :math:`\hat S` of the noise the
    channel actually carries (the null channel minus its true TTL, band-passed and cut like
    the data), over the K Fourier bins of the fit band. 1 for an efficient fit; a residual
    dominated by something that is not the channel's noise — ringing, unmodelled signal,
    a broken design — shows up as its power ratio.
``stationarity``
    the rms of each tenth of the fit residual over the rms of the median tenth (largest
    ratio). Edge transients and drifts make it large; a stationary residual gives ~1.
``subtraction_gain``
    :math:`\sqrt{\int S_{\rm TTL}\,df / \int S_{\delta X}\,df}` over the ASD band, for X, Y
    and Z (smallest): below 1 the subtraction put more TTL into the channel than it removed.
``subtraction_harm``
    the fraction of the ASD band (in log frequency, bins weighted by their width in decades)
    where the subtraction raises a Michelson channel: ``after_asd`` above ``before_asd`` by
    more than ``subtraction_harm_sigma`` times the scatter of their ratio (largest over X, Y,
    Z). The integrated gain can stay above 1 while the top of the band gets worse; this
    catches it bin by bin.
``sigma_prior``
    the largest 1σ of a TTL constant over the prior half-range ``ttl.magnitude``: above 1 the
    data constrain that coefficient less than the prior already does.
``condition``
    the largest condition number of the column-scaled design over the rotations.
``glitch``
    the largest mean power of the first difference of a TDI series the estimate reads (each
    rotation over the fit window, X, Y, Z) over ``glitch_window`` seconds, over that of the
    median window (:func:`glitch_ratio`). Stationary noise gives a few (measured: at most 4 at
    2 h, 9.5 at 1 day over 21 channels); a glitch, a jump of the local power by orders of
    magnitude within a few samples, gives its power ratio (a 1000x glitch in 50 samples: 1e6).
    The fit is then failed, not masked: the glitch's samples stay in the estimate. Windows
    that reach into a data gap are left out.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping

import numpy as np
from scipy import fft as sp_fft
from scipy.integrate import trapezoid

from ..spectra import band_mask

log = logging.getLogger(__name__)

#: check name -> (config key of its bound, True if the value must stay below the bound)
CHECKS: dict[str, tuple[str, bool]] = {
    "chi2": ("chi2_max", True),
    "stationarity": ("stationarity_max", True),
    "subtraction_gain": ("subtraction_gain_min", False),
    "subtraction_harm": ("subtraction_harm_max", True),
    "sigma_prior": ("sigma_prior_max", True),
    "condition": ("condition_max", True),
    "glitch": ("glitch_max", True),
}
#: fewer windows than this and the glitch ratio is not applicable (NaN): no median to compare with
GLITCH_MIN_WINDOWS = 10


def _smoothed(power: np.ndarray, bins: int) -> np.ndarray:
    if bins > 1:
        power = np.convolve(power, np.ones(bins) / bins, mode="same")
    return power


#: a channel whose noise rms is below this fraction of the data's carries no noise to compare with
NOISELESS = 1e-12


def chi2_dof(residual: np.ndarray, noise: np.ndarray, fs: float, band: tuple[float, float],
             smooth_bins: int = 64, data_rms: float | None = None) -> float:
    """Mean over the band's Fourier bins of the residual periodogram over the smoothed noise one.

    NaN (not applicable) for a noiseless simulation: noise rms below :data:`NOISELESS` × ``data_rms``.
    """
    residual = np.asarray(residual, dtype=float)
    noise = np.asarray(noise, dtype=float)
    if residual.shape != noise.shape or residual.ndim != 1:
        raise ValueError(f"residual and noise must be equal-length 1-d series, got {residual.shape} and {noise.shape}")
    if data_rms is not None and np.sqrt(np.mean(noise**2)) <= NOISELESS * data_rms:
        return float("nan")
    f = sp_fft.rfftfreq(residual.size, 1.0 / fs)
    p_res = np.abs(sp_fft.rfft(residual)) ** 2
    s_noise = _smoothed(np.abs(sp_fft.rfft(noise)) ** 2, smooth_bins)
    sel = band_mask(f, band) & (s_noise > 0)
    if not sel.any():
        raise ValueError(f"no Fourier bin with noise power in the band {band} Hz")
    return float(np.mean(p_res[sel] / s_noise[sel]))


def stationarity(residual: np.ndarray, parts: int = 10) -> float:
    """Largest rms of one of ``parts`` equal pieces over the median piece's rms."""
    residual = np.asarray(residual, dtype=float)
    if residual.size < parts:
        raise ValueError(f"a residual of {residual.size} samples cannot be split in {parts}")
    rms = np.array([np.sqrt(np.mean(p**2)) for p in np.array_split(residual, parts)])
    med = np.median(rms)
    return float(np.inf if med == 0 else rms.max() / med)


def subtraction_gain(f: np.ndarray, ttl_asd: np.ndarray, residual_asd: np.ndarray) -> float:
    """Smallest over channels of rms(TTL) / rms(TTL residual), integrating ASD² over ``f``."""
    f = np.asarray(f, dtype=float)
    ttl = np.atleast_2d(ttl_asd)
    res = np.atleast_2d(residual_asd)
    before = trapezoid(ttl**2, f, axis=-1)
    after = trapezoid(res**2, f, axis=-1)
    with np.errstate(divide="ignore"):
        gain = np.sqrt(np.where(after > 0, before / after, np.inf))
    return float(gain.min())


def subtraction_raises(before_asd: np.ndarray, after_asd: np.ndarray, averages: np.ndarray, k_sigma: float
                       ) -> np.ndarray:
    r"""Where the subtraction raises a channel beyond the ASDs' own scatter, (channel, frequency) bool.

    ``averages`` (frequency,) is the equivalent number K of independent periodogram values per
    log bin (:func:`tqpipe.spectra.tdi_asd_averages`): each ASD's log scatters by
    :math:`1/(2\sqrt K)`, the log of the ratio of two independent ones by :math:`1/\sqrt{2K}`.
    A bin raises the channel where :math:`\ln(\mathrm{after}/\mathrm{before}) > k/\sqrt{2K}`.
    Before and after share the channel's noise realisation, so their ratio scatters less than
    for independent estimates: the criterion is conservative (fewer false flags, not more).
    """
    before, after = np.atleast_2d(before_asd), np.atleast_2d(after_asd)
    k = np.asarray(averages, dtype=float)
    if before.shape != after.shape or before.shape[-1] != k.size:
        raise ValueError(f"before {before.shape}, after {after.shape} and averages {k.shape} do not share one "
                         "frequency grid")
    if not k_sigma > 0:
        raise ValueError(f"estimation.self_checks.subtraction_harm_sigma must be positive, got {k_sigma!r}")
    with np.errstate(divide="ignore", invalid="ignore"):
        log_ratio = np.log(after / before)
    return np.nan_to_num(log_ratio, nan=0.0, posinf=np.inf) > k_sigma / np.sqrt(2.0 * k)


def subtraction_harm(raises: np.ndarray, width: np.ndarray) -> float:
    """Largest over channels of the fraction of the band (bins weighted by ``width``, decades)
    where :func:`subtraction_raises` holds."""
    raises = np.atleast_2d(np.asarray(raises, dtype=bool))
    width = np.asarray(width, dtype=float)
    if raises.shape[-1] != width.size or not np.all(width > 0):
        raise ValueError(f"raises {raises.shape} and bin widths {width.shape} (all > 0) must share the frequency grid")
    return float((raises @ width).max() / width.sum())


def glitch_ratio(x: np.ndarray, window: int, valid: np.ndarray | None = None) -> tuple[float, int]:
    """(largest over median window power of the first difference of ``x``, first sample of that
    window), over non-overlapping windows of ``window`` samples; NaN when there are fewer than
    :data:`GLITCH_MIN_WINDOWS` windows or the median window is silent. ``valid``: the samples
    that exist; a window that reaches into a gap is left out (the step at a gap edge is no glitch)."""
    d = np.diff(np.asarray(x, dtype=float))
    n = d.size // window
    if window < 1 or n < GLITCH_MIN_WINDOWS:
        return float("nan"), 0
    power = np.mean(d[: n * window].reshape(n, window) ** 2, axis=1)
    if valid is not None:
        valid = np.asarray(valid, dtype=bool)
        whole = (valid[1:] & valid[:-1])[: n * window].reshape(n, window).all(axis=1)
        if whole.sum() < GLITCH_MIN_WINDOWS:
            return float("nan"), 0
        power = np.where(whole, power, np.nan)
    median = float(np.nanmedian(power))
    worst = int(np.nanargmax(power))
    return (float(power[worst] / median) if median > 0 else float("nan")), worst * window


def verdict(values: Mapping[str, float], bounds: Mapping[str, float]) -> tuple[bool, list[str]]:
    """(fit_ok, names of the failed checks in :data:`CHECKS` order). A NaN chi2 (noiseless
    channel) is not applicable and passes; any other NaN fails."""
    failed = []
    for name, (key, below) in CHECKS.items():
        value, bound = float(values[name]), float(bounds[key])
        if name in ("chi2", "glitch") and np.isnan(value):  # not applicable
            continue
        ok = value <= bound if below else value >= bound
        if not ok:
            failed.append(name)
    if failed:
        log.info("self-checks failed: %s", ", ".join(f"{n}={values[n]:.3g}" for n in failed))
    return not failed, failed
