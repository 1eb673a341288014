r"""Laser residual of combinations relative to X1, from the delay algebra on reference delays.

A laser-free (for commuting delays) combination leaves, with time-varying delays, the laser
residual :math:`p(t) - p(t - \Delta(t))` (for a closed walk :math:`\Delta` is the total shift
of :math:`T_{\rm tot}`).  :math:`\Delta` is a few nanoseconds at most, so to first order the
residual is :math:`\Delta(t)\,\dot p(t)`: for any laser spectrum its ASD is proportional to
:math:`\Delta`, and the ratio of two combinations' residuals is the ratio of their rms shifts
-- independent of the laser noise.  The meter therefore needs no laser simulation:

* ``measured`` evaluates the combination with the engine on the exact η of lasers with a
  linear phase, :math:`p_s(t) = t` (then :math:`\eta_{ij} = -d_{ij}(t)` and the output *is*
  :math:`\Delta(t)`, for a general combination too), and returns its rms relative to X1's;
* ``shift`` takes :math:`\Delta(t)` of a walk straight from the operator chain
  (``DelayModel.nested_shift``), free of any interpolation: a cross-check of ``measured``.

The delays are :func:`reference_delays`: an analytic model of realistic time-varying,
unequal TianQin delays (:math:`d_{ij} \ne d_{ji}`).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ... import labels
from ..combination import Combination
from .classify import X1_PATH
from .walks import Hop, parse_path, total_chain, walk_combination

logger = logging.getLogger(__name__)

#: TianQin Kepler period used for the breathing of the reference delays (s)
BREATHING_PERIOD = 3.64 * 86400.0

#: samples cut at each end of the evaluated residual (interpolation stencils reach outside)
EDGE = 200


def reference_delays(n: int, fs: float, *, drift_scale: float = 1.0, seed: int = 1,
                     t0: float = 0.0) -> np.ndarray:
    r"""Delays (6, n) in ``labels.LINKS`` order, realistic for TianQin.

    Per arm (12/21, 23/32, 31/13):
    :math:`d_{\rm arm}(t) = 0.5777\,\mathrm{s} + o + s\,[r t + A\sin(2\pi t/P + \phi)]`
    with offsets o of ±(2…7)e-4 s (unequal arms), rates r of a few 1e-9, breathing
    amplitude A ≈ 5e-4 s at the period P = 3.64 d and phases 120° apart (so
    :math:`|\dot d| \approx 10^{-8}`, :math:`|\ddot d| \approx 2\times10^{-13}\,\mathrm{s^{-1}}`),
    ``s = drift_scale``.  The two directions of an arm differ by a constant
    ~1e-5 s plus a small rate (1e-10): :math:`d_{ij} \ne d_{ji}`, as for a rotating
    constellation.
    """
    rng = np.random.default_rng(np.random.SeedSequence([seed, 4040]))
    t = t0 + np.arange(n) / fs
    arms = {"12": 3.1e-4, "23": -2.2e-4, "31": 6.5e-4}
    out = np.empty((6, n))
    for a_idx, (arm, off) in enumerate(arms.items()):
        rate = rng.uniform(-3e-9, 3e-9)
        amp = rng.uniform(4e-4, 6e-4)
        ph = 2 * np.pi * a_idx / 3 + rng.uniform(-0.2, 0.2)
        common = 0.5777 + off + drift_scale * (rate * t + amp * np.sin(2 * np.pi * t / BREATHING_PERIOD + ph))
        for sign, link in ((+1, arm), (-1, arm[::-1])):
            asym = sign * rng.uniform(0.5e-5, 1.5e-5) + drift_scale * sign * rng.uniform(0.5e-10, 1.5e-10) * t
            out[labels.LINKS.index(link)] = common + asym
    return out


@dataclass(frozen=True)
class ResidualSetup:
    """Reference delays of the residual measurement (:func:`reference_delays`)."""

    duration: float = 7200.0
    fs: float = 5.0
    delay_seed: int = 1
    drift_scale: float = 1.0
    order: int = 31
    #: replace d_ij, d_ji by their arm mean +- the constant initial asymmetry (they drift alike)
    drift_alike: bool = False


class ResidualMeter:
    r"""First-order laser residual of combinations relative to X1 on one set of delays (module doc)."""

    def __init__(self, setup: ResidualSetup = ResidualSetup()):
        from ..delays import DelayModel

        self.setup = setup
        n = int(round(setup.duration * setup.fs))
        if n < 4 * EDGE:
            raise ValueError(f"residual measurement needs at least {4 * EDGE} samples (duration x fs), got {n}")
        ltt = reference_delays(n, setup.fs, drift_scale=setup.drift_scale, seed=setup.delay_seed)
        if setup.drift_alike:
            for ij in ("12", "23", "31"):
                a, b = labels.LINKS.index(ij), labels.LINKS.index(ij[::-1])
                mean = 0.5 * (ltt[a] + ltt[b])
                half = 0.5 * (ltt[a, 0] - ltt[b, 0])
                ltt[a], ltt[b] = mean + half, mean - half
        # lasers p_s(t) = t: eta_ij = D_ij p_j - p_i = -d_ij(t), exactly
        self.meas = {f"eta_{ij}": -ltt[k] for k, ij in enumerate(labels.LINKS)}
        self.dm = DelayModel(ltt, setup.fs)
        x1 = parse_path(X1_PATH)
        self._ref_rms = self._rms(walk_combination(x1))
        self._ref_shift = self._shift_rms(x1)

    def _rms(self, comb: Combination) -> float:
        from ..evaluate import evaluate

        v, _ = evaluate(comb, self.meas, self.dm, order=self.setup.order)
        v = np.asarray(v, dtype=float)[EDGE:-EDGE]
        ok = np.isfinite(v)
        if not ok.any():
            raise ValueError(f"combination {comb.name!r} has no valid samples on {self.setup.duration} s")
        return float(np.sqrt(np.mean(v[ok] ** 2)))

    def _shift_rms(self, walk: Sequence[Hop]) -> float:
        tau = self.dm.nested_shift(total_chain(walk)) / self.dm.fs
        ok = np.isfinite(tau)
        return float(np.sqrt(np.mean(tau[ok] ** 2)))

    def measured(self, comb: Combination) -> float:
        """rms of the engine-evaluated residual (linear-phase lasers) relative to X1's."""
        return self._rms(comb) / self._ref_rms

    def shift(self, walk: Sequence[Hop]) -> float:
        """rms of the exact total shift of the walk relative to X1's."""
        return self._shift_rms(walk) / self._ref_shift


def measure_residuals(combinations: Mapping[str, Combination], setup: ResidualSetup = ResidualSetup()
                      ) -> dict[str, float]:
    """Laser residual relative to X1 of arbitrary combinations (e.g. catalogue entries)."""
    meter = ResidualMeter(setup)
    return {k: meter.measured(c) for k, c in combinations.items()}
