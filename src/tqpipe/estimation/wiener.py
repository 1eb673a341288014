r"""The optimal (Wiener) frequency-dependent TTL subtraction.

The direct subtraction removes :math:`\hat X = \hat\theta\cdot\hat R` from X at every
frequency. :math:`\hat R` is built from the measured angles, so :math:`\hat X` is the TTL
plus the DWS sensing noise pushed through the coefficients,
:math:`\hat X = X_{\rm TTL} + \hat\theta\cdot R_E`, with spectrum
:math:`S_{\hat X} = S_{\rm TTL} + S_{\rm inj}`. Where :math:`S_{\rm inj} > S_{\rm TTL}`
the direct subtraction adds more noise than TTL it removes. The linear filter h(f) that
minimises the residual power :math:`E|X_{\rm TTL} - h\hat X|^2` is

.. math:: h(f) = \frac{S_{\rm TTL}}{S_{\rm TTL} + S_{\rm inj}}
               = 1 - \frac{S_{\rm inj}}{S_{\hat X}},

and it leaves :math:`S_{\rm TTL}S_{\rm inj}/(S_{\rm TTL} + S_{\rm inj}) \le
\min(S_{\rm TTL}, S_{\rm inj})` in place of :math:`S_{\rm inj}`.

Both spectra come from the run's own data, not from the config:

- :math:`S_{\hat X}` is the log-binned PSD of the fitted model through X;
- :math:`S_{\rm inj}` is that of :math:`\hat\theta\cdot R_D`, with :math:`R_D` the regressors
  of the difference between the primary and the redundant readout. The true angles cancel
  in that difference, and the two sensing noises are independent and equal in level, so
  the difference carries twice the noise power of one readout (:math:`S_{\rm inj} =
  S_D/2`), or four times that of their mean (:math:`S_D/4`, ``estimation.dws_readouts:
  average``).

h is clipped to [0, 1] (an estimated :math:`S_{\rm inj}` above :math:`S_{\hat X}` is
scatter, and no TTL is left to remove there). It is interpolated linearly in log f between
the log-bin centres (held constant beyond the first and last) and applied as a zero-phase
filter: one FFT of the series extended by its odd reflection at both ends
(:func:`tqpipe.spectra.zero_phase`'s edge treatment), so the subtracted model stays a time
series of the same length.
"""

from __future__ import annotations

import logging

import numpy as np
from scipy import fft as sp_fft

log = logging.getLogger(__name__)

#: S_inj / S_D: the injected noise over that of the readout difference, per readout choice
INJECTED_OVER_DIFFERENCE = {"primary": 0.5, "average": 0.25}


def wiener_gain(model_psd: np.ndarray, difference_psd: np.ndarray, readouts: str = "primary") -> np.ndarray:
    """h = 1 - S_inj/S_model on the log bins, clipped to [0, 1] (``readouts``: estimation.dws_readouts)."""
    if readouts not in INJECTED_OVER_DIFFERENCE:
        raise ValueError(f"estimation.dws_readouts must be one of {sorted(INJECTED_OVER_DIFFERENCE)}, got {readouts!r}")
    model = np.asarray(model_psd, dtype=float)
    injected = INJECTED_OVER_DIFFERENCE[readouts] * np.asarray(difference_psd, dtype=float)
    if model.shape != injected.shape:
        raise ValueError(f"model PSD {model.shape} and readout-difference PSD {injected.shape} differ in shape")
    with np.errstate(divide="ignore", invalid="ignore"):
        h = 1.0 - injected / model
    return np.clip(np.nan_to_num(h, nan=0.0), 0.0, 1.0)


def apply_gain(x: np.ndarray, fs: float, frequency: np.ndarray, gain: np.ndarray, pad: int) -> np.ndarray:
    """``x`` (..., n) through the real, zero-phase gain ``gain`` given at the log-bin centres
    ``frequency`` (interpolated in log f, constant outside), ``pad`` samples of odd reflection
    at each end."""
    x = np.asarray(x, dtype=float)
    f_bins, g_bins = np.asarray(frequency, dtype=float), np.asarray(gain, dtype=float)
    if f_bins.ndim != 1 or g_bins.shape[-1] != f_bins.size or np.any(np.diff(f_bins) <= 0):
        raise ValueError("gain must be given on increasing log-bin frequencies (one value per bin)")
    n = x.shape[-1]
    pad = max(0, min(int(pad), n - 1))
    first, last = x[..., :1], x[..., -1:]
    ext = np.concatenate([2 * first - x[..., pad:0:-1], x, 2 * last - x[..., -2:-pad - 2:-1]], axis=-1) if pad else x
    m = sp_fft.next_fast_len(ext.shape[-1], real=True)
    f = sp_fft.rfftfreq(m, 1.0 / fs)
    logf = np.log(np.maximum(f, f_bins[0]))
    h = np.interp(logf, np.log(f_bins), g_bins)
    out = sp_fft.irfft(sp_fft.rfft(ext, n=m, axis=-1) * h, n=m, axis=-1)
    return out[..., pad: pad + n]
