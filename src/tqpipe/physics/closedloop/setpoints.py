"""Set-points of the loops: breathing-driven references, the modulation, band correlation."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy import signal

from ... import labels
from ._checks import check_mode


def second_derivative(x: np.ndarray, dt: float) -> np.ndarray:
    """Second time derivative of slowly varying samples (last axis), centred differences."""
    if x.shape[-1] < 3:
        return np.zeros_like(x)
    x = x - x[..., :1]
    return np.gradient(np.gradient(x, dt, axis=-1, edge_order=2), dt, axis=-1, edge_order=2)


def setpoints(mode: str, psi_left: np.ndarray, psi_right: np.ndarray, locked_angle: float
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Breathing-driven references of one satellite from the beam angles ``psi_left`` (+) and
    ``psi_right`` (−) given about the satellite x axis of the symmetric frame.

    Returns (Φ_ref, α1_ref, α2_ref): satellite yaw reference (physical sense) and the MOSA
    opening-angle set-points relative to the satellite. ``locked_angle`` (rad, > 0) is |α2|
    of the locked MOSA in single mode.
    """
    check_mode(mode)
    if mode == "single":
        phi_ref = psi_right + locked_angle          # satellite turns so the locked MOSA points at its beam
        a2 = np.full_like(psi_right, -locked_angle)
    else:
        phi_ref = 0.5 * (psi_left + psi_right)      # satellite x on the bisector
        a2 = psi_right - phi_ref
    a1 = psi_left - phi_ref
    return phi_ref, a1, a2


def modulation_signal(cfg: Mapping[str, Any], t: np.ndarray) -> np.ndarray:
    """Six set-point modulations m (mosa, time) in rad, MOSA order of :data:`labels.MOSAS`."""
    mod = cfg["modulation"]
    amp, fm = float(mod["amplitude"]), float(mod["frequency"])
    ph = np.deg2rad([float(mod["phases"][m]) for m in labels.MOSAS])
    return amp * np.sin(2 * np.pi * fm * t[None, :] + ph[:, None])


def band_correlation(x: np.ndarray, y: np.ndarray, fs: float, band: tuple[float, float],
                     order: int = 4) -> float:
    """Correlation coefficient of ``x`` and ``y`` after a zero-phase Butterworth band-pass;
    5 periods of the lower band edge are discarded at each end."""
    lo, hi = float(band[0]), float(band[1])
    hi = min(hi, 0.45 * fs)
    sos = signal.butter(order, [lo, hi], btype="bandpass", fs=fs, output="sos")
    xf = signal.sosfiltfilt(sos, x)
    yf = signal.sosfiltfilt(sos, y)
    cut = int(round(5 * fs / lo))
    if xf.size > 4 * cut:
        xf, yf = xf[cut:-cut], yf[cut:-cut]
    xf, yf = xf - xf.mean(), yf - yf.mean()
    den = math.sqrt(float(np.dot(xf, xf)) * float(np.dot(yf, yf)))
    return float(np.dot(xf, yf) / den) if den > 0 else float("nan")

