r"""The phasemeter's anti-aliasing filter: design, measured response, application.

The instrument is simulated at the physics rate :math:`f_p = k f_s` (``k`` =
``instrument.laser_oversample``), filtered by a linear-phase FIR low-pass :math:`h` (Kaiser
window, pass band up to :math:`f_{\rm pass}`, stop band from :math:`f_{\rm stop}` with
``attenuation`` dB) and decimated by ``k`` to the output rate :math:`f_s`:

.. math:: y_n = \sum_{m=-c}^{c} h_m\, x(t_n - m/f_p),\qquad t_n = t_0 + n/f_s .

The filter has :math:`2c+1` taps, so a causal phasemeter would delay its output by the group
delay :math:`c/f_p`; the output sample is time-stamped at the centre of the filter window
(the group delay is compensated exactly, so TDI uses the true light travel times unchanged).
This matters: an uncompensated delay :math:`\tau` acts like a ranging error
:math:`\dot d\,\tau` and leaves :math:`\dot d\,\tau\,\dot p` of laser noise in every TDI
combination (≈5 pm/Hz^1/2 for τ = 17 s, ḋ = 1e-8). With the symmetric kernel the first-order
filter–delay coupling :math:`\dot d\sum_m m\,h_m` vanishes; what is left is
:math:`\dot d\,|H'(f)|\,2\pi f\,p(f)`, zero to the ripple in the pass band.

Terms that are simulated band-limited at :math:`f_s` (every noise but the lasers, TTL, clock
terms) need no physics-rate copy: for a series band-limited below :math:`f_s/2`, the ideal
up-sampling followed by :math:`h` and decimation equals the convolution at :math:`f_s` with
the polyphase branch :math:`g_n = k\,h_{kn}` (the images of such a series lie above
:math:`f_s/2`, where :math:`h` is in its stop band when :math:`f_{\rm stop} \le f_s/2`).
The DWS readouts come out of the same phasemeter, so the estimation applies the same
:math:`g` to the angles it builds its regressors from.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import signal

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PhasemeterFilter:
    """A zero-phase (centre-stamped) FIR anti-aliasing filter and its decimation factor."""

    taps_physics: np.ndarray  # h, (2c+1,) at the physics rate
    oversample: int  # k
    fs: float  # output rate (Hz)

    @property
    def half_physics(self) -> int:
        """c: taps on each side of the centre at the physics rate."""
        return (self.taps_physics.size - 1) // 2

    @property
    def half_length(self) -> int:
        """Output samples lost at each end of a filtered series (c / k)."""
        return self.half_physics // self.oversample

    @property
    def taps(self) -> np.ndarray:
        """g: the filter as it acts on series band-limited at the output rate, (2c/k + 1,)."""
        return self.oversample * self.taps_physics[:: self.oversample]

    @property
    def group_delay(self) -> float:
        """Group delay of the causal filter (s), compensated by the time stamps."""
        return self.half_physics / (self.oversample * self.fs)

    def apply(self, x: np.ndarray) -> np.ndarray:
        """g along the last axis of series sampled at ``fs``; ``half_length`` samples lost per end."""
        x = np.asarray(x, dtype=float)
        return signal.oaconvolve(x, self.taps.reshape((1,) * (x.ndim - 1) + (-1,)), mode="valid", axes=-1)

    def decimate(self, x_physics: np.ndarray) -> np.ndarray:
        """h and decimation of physics-rate series (last axis, ``k (m-1) + 2c + 1`` samples,
        starting ``c`` samples before the first output) to the m output samples."""
        x = np.asarray(x_physics, dtype=float)
        h = self.taps_physics.reshape((1,) * (x.ndim - 1) + (-1,))
        return signal.oaconvolve(x, h, mode="valid", axes=-1)[..., :: self.oversample]

    def response(self, f: np.ndarray) -> np.ndarray:
        """|H(f)| of the physics-rate filter (1 in the pass band, 0 in the stop band)."""
        _, resp = signal.freqz(self.taps_physics, worN=np.asarray(f, dtype=float), fs=self.oversample * self.fs)
        return np.abs(resp)

    def attrs(self, f_pass: float, f_stop: float) -> dict[str, Any]:
        """Measured characteristics for the product's attributes."""
        f = np.linspace(0.0, self.oversample * self.fs / 2, 40001)
        a = self.response(f)
        return {
            "aa_filter": "Kaiser-window linear-phase FIR, zero phase (time stamps at the window centre)",
            "aa_physics_rate": self.oversample * self.fs,
            "aa_taps": int(self.taps_physics.size),
            "aa_pass_band": float(f_pass),
            "aa_stop_band": float(f_stop),
            "aa_pass_ripple": float(np.max(np.abs(a[f <= f_pass] - 1.0))),
            "aa_stop_attenuation_db": float(-20 * np.log10(np.max(a[f >= f_stop]))),
            "aa_group_delay_compensated": self.group_delay,
        }


def design(fs: float, oversample: int, cfg: Mapping[str, Any]) -> PhasemeterFilter:
    """Kaiser FIR for ``instrument.anti_aliasing`` (``pass_band``, ``stop_band`` Hz, ``attenuation`` dB).

    The tap count is rounded up so that c is a multiple of k: the centre tap then falls on an
    output sample and :math:`g` is symmetric.
    """
    f_pass, f_stop, att = (float(cfg[k]) for k in ("pass_band", "stop_band", "attenuation"))
    k = int(oversample)
    if not 0 < f_pass < f_stop <= fs / 2:
        raise ValueError(f"instrument.anti_aliasing: need 0 < pass_band ({f_pass}) < stop_band ({f_stop}) "
                         f"<= fs/2 = {fs / 2} Hz (the output-rate terms' images start at fs/2)")
    if not att > 20:
        raise ValueError(f"instrument.anti_aliasing.attenuation must exceed 20 dB, got {att}")
    fp = k * fs
    numtaps, beta = signal.kaiserord(att, (f_stop - f_pass) / (fp / 2))
    step = 2 * k
    numtaps = int(np.ceil((numtaps - 1) / step)) * step + 1
    taps = signal.firwin(numtaps, 0.5 * (f_pass + f_stop), window=("kaiser", beta), fs=fp)
    filt = PhasemeterFilter(taps, k, float(fs))
    log.info("anti-aliasing FIR: %d taps at %g Hz, pass %g Hz, stop %g Hz, %g dB, group delay %.2f s (compensated)",
             numtaps, fp, f_pass, f_stop, att, filt.group_delay)
    return filt


def from_taps(taps: np.ndarray, oversample: int, fs: float) -> PhasemeterFilter:
    """The filter a measurement file records (``phasemeter_filter_taps``)."""
    taps = np.asarray(taps, dtype=float)
    if taps.ndim != 1 or taps.size % 2 == 0 or (taps.size - 1) % (2 * int(oversample)):
        raise ValueError(f"phasemeter filter taps: need an odd count with (count-1) divisible by 2*{oversample}, "
                         f"got {taps.shape}")
    return PhasemeterFilter(taps, int(oversample), float(fs))
