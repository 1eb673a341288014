"""The six lasers of the instrument at the physics rate and their part of each measurement
(:mod:`tqpipe.physics.instrument`; the lasers' couplings are their registry entry's,
:data:`tqpipe.physics.sources.SOURCES`)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .. import labels
from ..rng import stream_rng
from ..tdi.delays import BandLimitedSeries
from . import noise, phasemeter
from .sources import SOURCES, MEASUREMENTS, add_term, instance_of

#: seconds of laser simulated beyond the filter window at both ends (covers d + stencil)
LASER_MARGIN = 8.0


class Lasers:
    r"""The six lasers (phase, m), band-limited to fs/2 so they can be read at any time.

    Each laser has the full model spectrum. With ``common_below`` = :math:`f_c > 0` the six
    share one component :math:`c` below :math:`f_c` and are independent above it:
    :math:`p_{ij} = W_L * c + W_H * n_{ij}`, :math:`|W_L|^2 = 1/(1 + (f/f_c)^8)`,
    :math:`|W_H|^2 = 1 - |W_L|^2` (99.8 % independent at 2 f_c). Why: free-running lasers
    wander by ~100 m of phase over a day, a beatnote between two of them is that large, and
    its float64 rounding alone puts ~0.07 pm/Hz^1/2 into X (measured). The shared wander
    never needs to be stored: it cancels exactly in every local beat (RFI, TMI) and enters
    an ISI only as :math:`c(t-d) - c(t) = -\int_0^1 d\,\dot c(t - x d)\,dx`, evaluated by
    4-point Gauss–Legendre quadrature of the band-limited rate :math:`\dot c` (m/s, small),
    exact for a component that varies on 1e4 s scales across d ≈ 0.58 s.
    """

    GAUSS = np.polynomial.legendre.leggauss(4)

    def __init__(self, n: int, fs: float, seed: int, ncfg: Mapping[str, Any], oversample: int,
                 common_below: float = 0.0, margin: float = LASER_MARGIN):
        entry = ncfg["laser"]
        self.enabled = bool(entry["enabled"])
        self.n = n
        if not self.enabled:
            return
        if oversample < 2:
            raise ValueError(f"instrument.laser_oversample must be >= 2, got {oversample}")
        if common_below < 0:
            raise ValueError(f"instrument.laser_common_below must be >= 0, got {common_below}")
        pad = int(np.ceil(margin * fs)) * oversample
        n_sim = n * oversample + 2 * pad
        args = ("laser", n_sim, fs * oversample, entry["level"])
        # the full spectrum up to the physics rate's Nyquist: the anti-aliasing filter acts later
        kwargs = {"f_min": ncfg["f_min"], "f_knee": entry.get("f_knee")}
        fc = float(common_below)
        w_high = None
        self.common_rate = None
        if fc > 0:
            def w_high(f):
                r = (f / fc) ** 4
                return r / np.sqrt(1.0 + r * r)

            def w_rate(f):  # d/dt of the shared low-frequency part
                return 2j * np.pi * f / np.sqrt(1.0 + (f / fc) ** 8)

            rate = noise.generate(*args, rng=stream_rng(seed, "laser", "common"), weight=w_rate, **kwargs)
            self.common_rate = BandLimitedSeries(rate, fs, oversample, pad, n)
        self.own = {m: BandLimitedSeries(noise.generate(*args, rng=stream_rng(seed, "laser", m),
                                                        weight=w_high, **kwargs), fs, oversample, pad, n)
                    for m in labels.MOSAS}

    def local(self, mosa: str, start: int, count: int) -> np.ndarray:
        """Own (independent) part of laser ``mosa`` on ``count`` fine-grid samples from ``start``."""
        if not self.enabled:
            return np.zeros(count)
        return self.own[mosa].sample_fine(start, count)

    def received(self, mosa: str, start: int, count: int, delay: np.ndarray) -> np.ndarray:
        """D p_mosa − (shared part at the receiver) on the fine grid: what laser ``mosa`` adds
        to a distant ISI (``delay`` in s on the same samples)."""
        if not self.enabled:
            return np.zeros(count)
        out = self.own[mosa].sample_fine(start, count, delay)
        if self.common_rate is not None:
            nodes, weights = self.GAUSS
            for x, w in zip(0.5 * (nodes + 1.0), 0.5 * weights):
                out -= w * delay * self.common_rate.sample_fine(start, count, x * delay)
        return out


def laser_terms(lasers: Lasers, ltt: np.ndarray, out: slice, aa: "phasemeter.PhasemeterFilter"
                 ) -> dict[str, np.ndarray]:
    """Laser part of every measurement, (mosa, m): the laser's couplings (``noise.SOURCES``)
    evaluated at the physics rate, anti-alias filtered and decimated onto the samples ``out``."""
    k, c = aa.oversample, aa.half_physics
    m = out.stop - out.start
    start, count = k * out.start - c, k * (m - 1) + 2 * c + 1
    pos = (start + np.arange(count)) / k  # fine samples in output-sample units
    grid = np.arange(ltt.shape[1])
    local = {mosa: lasers.local(mosa, start, count) for mosa in labels.MOSAS}
    couplings = SOURCES["laser"].couplings
    parts: dict[str, np.ndarray] = {}
    done: dict[tuple, np.ndarray] = {}  # measurements with the same couplings share one result
    for name in MEASUREMENTS:
        terms = tuple(cp for cp in couplings if name in cp.into)
        key = tuple((cp.weight, cp.instance) for cp in terms)
        if key not in done:
            rows = np.empty((6, m))
            for idx, ij in enumerate(labels.MOSAS):
                acc = None
                for cp in terms:
                    label, chain = instance_of(cp.instance, ij)
                    if chain:
                        # d varies on orbital time scales: linear interpolation is exact to ~1e-15 s
                        delay = np.interp(pos, grid, ltt[labels.LINKS.index(ij)])
                        x = lasers.received(label, start, count, delay)
                    else:
                        x = local[label]
                    acc = add_term(acc, cp.weight, x)
                rows[idx] = aa.decimate(acc)
            done[key] = rows
        parts[name] = done[key]
    return parts
