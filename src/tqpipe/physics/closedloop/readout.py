"""The DWS readout beyond white noise: the 1/f part of the sensing noise and the response
errors of the primary readout (gain, pitch–yaw cross-talk, cubic term).

Model (per MOSA, angles in rad, ``docs/physics.md``, "Closed loop"):

* sensing noise, both readouts: white of ASD ``asd/M`` (the streams ``("dws", mosa, angle)``
  and ``("dws_redundant", mosa, angle)``, unchanged) plus, with ``corner > 0``, an independent
  flicker part on the new streams ``("flicker", kind, mosa, angle)`` of level
  ``asd/M · sqrt(corner)``, so that ASD² = (asd/M)² (1 + corner/f̃), f̃ = sqrt(f² + f_min²);
* response, primary readout only (the loop's and the estimation's):
  ``η_m = (1 + g) η + c φ + k η³ + n_η`` and ``φ_m = (1 + g) φ + c η + k φ³ + n_φ``.

With every option at its default the functions here hand back the inputs untouched
(:attr:`DwsReadout.ideal`, :attr:`DwsReadout.coloured`): the default products stay the bits
they were.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ... import labels
from ...rng import stream_rng
from ..noise import generate_shape

log = logging.getLogger(__name__)

#: the response options of ``closed_loop.dws``: one number or one per MOSA
RESPONSE_KEYS: tuple[str, ...] = ("gain_error", "cross_talk", "cubic")
#: a cubic term that changes the DWS slope by more than this at the largest angle is no
#: longer a small correction of a linear readout (reported, not refused)
CUBIC_SLOPE_WARN = 0.1


def _per_mosa(value: Any, key: str) -> np.ndarray:
    """(6,) in :data:`labels.MOSAS` order from one number or a {mosa: number} mapping."""
    if isinstance(value, Mapping):
        missing = [m for m in labels.MOSAS if m not in value]
        if missing:
            raise ValueError(f"closed_loop.dws.{key} lacks MOSAs {missing}")
        return np.array([float(value[m]) for m in labels.MOSAS])
    return np.full(len(labels.MOSAS), float(value))


@dataclass(frozen=True)
class SatelliteReadout:
    """The primary-readout response of one satellite as the loop kernel reads it, rows
    (η1, φ1, η2, φ2): ``measured = response @ true + cubic · true³ + noise``; ``modulation``
    (2, N) the commanded MOSA yaw modulation, so that the loop still compares the readout with
    its nominal reading of the set-point (−m on φ) when the response is not the identity."""

    response: np.ndarray
    cubic: np.ndarray
    modulation: np.ndarray


@dataclass(frozen=True)
class DwsReadout:
    """The validated ``closed_loop.dws`` section as arrays: white per-sample std, flicker
    level, and the per-MOSA response of the primary readout."""

    std_white: float    # per-sample std of the white part (rad)
    flicker: float      # level of the flicker part, rad/Hz^1/2 at 1 Hz (0: white only)
    f_min: float        # Hz, flattening of the flicker part
    gain: np.ndarray    # (6,) gain error g
    cross: np.ndarray   # (6,) pitch–yaw cross-talk c
    cubic: np.ndarray   # (6,) cubic coefficient k, rad^-2

    @property
    def coloured(self) -> bool:
        """True when the sensing noise has a 1/f part."""
        return self.flicker > 0.0

    @property
    def ideal(self) -> bool:
        """True when the primary readout's response is the identity."""
        return not (np.any(self.gain) or np.any(self.cross) or np.any(self.cubic))

    def sensing(self, seed: int, ntot: int, fs: float, white: np.ndarray, kind: str, mosa: str,
                angle: str) -> np.ndarray:
        """The sensing noise of one readout angle: ``white`` (the unchanged white stream, already
        scaled) plus, if coloured, the flicker part on its own stream; ``white`` itself when not."""
        if not self.coloured:
            return white
        rng = stream_rng(seed, "closedloop", "flicker", kind, mosa, angle)
        return white + generate_shape("flicker", ntot, fs, self.flicker, rng, self.f_min)

    def respond(self, idx: int, eta: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The primary readout's response (noise-free) of MOSA ``idx`` to the true angles; the
        inputs themselves when the response is ideal. Same operations, in the same order, as
        the loop kernel's."""
        if self.ideal:
            return eta, phi
        g1, c, k = 1.0 + self.gain[idx], self.cross[idx], self.cubic[idx]
        return (g1 * eta + c * phi + k * (eta * eta * eta),
                g1 * phi + c * eta + k * (phi * phi * phi))

    def satellite(self, il: int, ir: int, modulation: np.ndarray) -> SatelliteReadout | None:
        """The kernel's view of the readouts of MOSAs ``il``, ``ir`` (None when ideal);
        ``modulation`` (mosa, N) the commanded yaw modulation of all six MOSAs."""
        if self.ideal:
            return None
        return SatelliteReadout(response_matrix(self, il, ir),
                                np.array([self.cubic[il]] * 2 + [self.cubic[ir]] * 2),
                                np.ascontiguousarray(modulation[[il, ir]], dtype=float))

    def attributes(self) -> dict[str, Any]:
        """Product attributes of the options in use (none at the defaults)."""
        out: dict[str, Any] = {}
        if self.coloured:
            out["dws_sensing_flicker_level"] = self.flicker
        if not self.ideal:
            out.update(dws_gain_error=self.gain, dws_cross_talk=self.cross, dws_cubic=self.cubic)
        return out


def dws_readout(cfg: Mapping[str, Any], fs: float) -> DwsReadout:
    """The readout of the validated ``closed_loop`` section ``cfg`` at ``fs`` (Hz)."""
    d = cfg["dws"]
    level = float(d["asd"]) / float(d["magnification"]) if d["enabled"] else 0.0
    return DwsReadout(
        std_white=level * math.sqrt(fs / 2),
        flicker=level * math.sqrt(float(d["corner"])),
        f_min=float(d["f_min"]),
        **{name: _per_mosa(d[key], key) for name, key in zip(("gain", "cross", "cubic"), RESPONSE_KEYS)},
    )


def response_matrix(readout: DwsReadout, il: int, ir: int) -> np.ndarray:
    """The linear part of the primary readout of one satellite, 4×4 on (η1, φ1, η2, φ2)."""
    r = np.zeros((4, 4))
    for block, idx in ((slice(0, 2), il), (slice(2, 4), ir)):
        g1, c = 1.0 + readout.gain[idx], readout.cross[idx]
        r[block, block] = [[g1, c], [c, g1]]
    return r


def sensing_asd(f: np.ndarray, cfg: Mapping[str, Any]) -> np.ndarray:
    """Model one-sided ASD (rad/Hz^1/2) of the DWS sensing noise of each angle at ``f`` (Hz):
    ``asd/M · sqrt(1 + corner/f̃)``, f̃ = sqrt(f² + f_min²) (zeros when disabled)."""
    d = cfg["dws"]
    f = np.asarray(f, dtype=float)
    if not d["enabled"]:
        return np.zeros_like(f)
    ft = np.sqrt(f * f + float(d["f_min"]) ** 2)
    return float(d["asd"]) / float(d["magnification"]) * np.sqrt(1.0 + float(d["corner"]) / ft)


def cubic_slope_change(readout: DwsReadout, eta: np.ndarray, phi: np.ndarray) -> float:
    """Largest relative change of the DWS slope the cubic term makes over the run,
    max 3|k| θ² over MOSAs and angles (0 without a cubic term); logged when large."""
    if not np.any(readout.cubic):
        return 0.0
    peak = np.maximum(np.max(eta * eta, axis=1), np.max(phi * phi, axis=1))
    change = float(np.max(3.0 * np.abs(readout.cubic) * peak))
    if change > CUBIC_SLOPE_WARN:
        log.warning("closed_loop.dws.cubic changes the DWS slope by %.3g at the largest angle: "
                    "beyond a small correction of a linear readout", change)
    return change
