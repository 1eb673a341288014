r"""Second-order tilt-to-length coupling: coefficients, pathlength signal and the DC-bias shift.

Per MOSA m and direction N (rx, tx) the TTL pathlength gains (``ttl.quadratic``,
``docs/assumptions.md``)

.. math:: \rho^{N}_{m} \mathrel{+}= Q^{N}_{m,\eta\eta}\,\eta_m^2 + Q^{N}_{m,\varphi\varphi}\,\varphi_m^2
          + Q^{N}_{m,\eta\varphi}\,\eta_m\varphi_m

of the *true* angles, with constant coefficients (m/rad²) drawn uniform within
±``ttl.quadratic.magnitude``, each from its own named random stream
``("ttl_quadratic", mosa, direction, term)`` so that no existing stream moves.

A DC bias :math:`b = \eta_{\rm meas} - \eta_{\rm true}` (and :math:`c` on φ) turns part of the
quadratic coupling into linear coupling in the measured angle:
:math:`Q(\eta_m - b)^2 = Q\eta_m^2 - 2Qb\,\eta_m + Qb^2`, so the linear constants seen in the
measured angles shift by :func:`linear_shift`:
:math:`\Delta C_\eta = -(2Q_{\eta\eta} b + Q_{\eta\varphi} c)`,
:math:`\Delta C_\varphi = -(2Q_{\varphi\varphi} c + Q_{\eta\varphi} b)`.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

import numpy as np

from .. import labels
from ..rng import stream_rng
from ..ttl import QUADRATIC_TERMS

log = logging.getLogger(__name__)

DIRECTIONS = ("rx", "tx")
#: the random-stream name of the quadratic coefficients (new: no linear stream moves)
STREAM = "ttl_quadratic"


def check_quadratic(cfg: Mapping[str, Any]) -> dict:
    """The ``ttl.quadratic`` section (schema defaults filled in by the caller), checked; errors name the key."""
    if not isinstance(cfg, Mapping):
        raise ValueError(f"ttl.quadratic must be a mapping, got {cfg!r}")
    known = ("enabled", "distribution", "magnitude")
    unknown = [k for k in cfg if k not in known]
    if unknown:
        raise ValueError(f"ttl.quadratic: unknown config key(s) {unknown}; expected {list(known)}")
    if not isinstance(cfg["enabled"], bool):
        raise ValueError(f"ttl.quadratic.enabled must be true or false, got {cfg['enabled']!r}")
    if cfg["distribution"] != "uniform":
        raise ValueError(f"ttl.quadratic.distribution: unknown value {cfg['distribution']!r}")
    mag = cfg["magnitude"]
    if isinstance(mag, bool) or not isinstance(mag, (int, float, np.integer, np.floating)) \
            or not np.isfinite(mag) or mag < 0:
        raise ValueError(f"ttl.quadratic.magnitude must be a finite number >= 0 (m/rad^2), got {mag!r}")
    return {"enabled": cfg["enabled"], "distribution": cfg["distribution"], "magnitude": float(mag)}


def quadratic_coefficients(cfg: Mapping[str, Any], seed: int) -> np.ndarray | None:
    """The 36 quadratic coefficients (mosa, direction, term) in m/rad², or None when ``enabled`` is off."""
    c = check_quadratic(cfg)
    if not c["enabled"]:
        return None
    mag = c["magnitude"]
    out = np.zeros((len(labels.MOSAS), len(DIRECTIONS), len(QUADRATIC_TERMS)))
    for m, mosa in enumerate(labels.MOSAS):
        for d, direction in enumerate(DIRECTIONS):
            for q, term in enumerate(QUADRATIC_TERMS):
                out[m, d, q] = stream_rng(seed, STREAM, mosa, direction, term).uniform(-mag, mag)
    return out


def rho_quadratic(coeffs: np.ndarray, direction: int, eta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Second-order part of ρ^N for all six MOSAs, (mosa, time) m, from angles (mosa, time) rad."""
    q = coeffs[:, direction]  # (mosa, term)
    return q[:, 0, None] * (eta * eta) + q[:, 1, None] * (phi * phi) + q[:, 2, None] * (eta * phi)


def linear_shift(coeffs: np.ndarray, bias_eta: float, bias_phi: float) -> np.ndarray:
    r"""Shift of the linear constants (mosa, direction, angle) in the measured angles caused by
    DC biases ``bias_eta``/``bias_phi`` = measured − true: −(2 Q_ηη b + Q_ηφ c), −(2 Q_φφ c + Q_ηφ b)."""
    coeffs = np.asarray(coeffs, dtype=float)
    q_ee, q_pp, q_ep = coeffs[..., 0], coeffs[..., 1], coeffs[..., 2]
    return np.stack([-(2.0 * q_ee * bias_eta + q_ep * bias_phi),
                     -(2.0 * q_pp * bias_phi + q_ep * bias_eta)], axis=-1)


def operating_point_shift(measurements, dws_bias: float) -> np.ndarray | None:
    r"""The change of the 48 linear coefficients that a constant DWS readout bias b causes in
    the closed loop, or None where it causes none.

    The pointing control nulls the *measured* angle, so with a readout bias b the true angle
    settles at −b (the loops integrate; the transient is discarded) and the readout is what it
    was. TTL linear in the angles then changes by a constant only, which the band-pass removes;
    second-order TTL (``ttl_quadratic_coefficients``) re-expands around the new operating
    point, :math:`Q(\eta - b)^2 = Q\eta^2 - 2Qb\,\eta + Qb^2`, so the constants become
    C + ΔC with ΔC = :func:`linear_shift` (drifts unchanged)."""
    q = coefficients_of(measurements)
    if dws_bias == 0.0 or q is None:
        return None
    shift = np.zeros((len(labels.MOSAS), 2, 2, 2))  # mosa, direction, angle, term: parameter_names() order
    shift[..., 0] = linear_shift(q, dws_bias, dws_bias)
    return shift.reshape(-1)


def magnitude_of(measurements) -> float:
    """``ttl.quadratic.magnitude`` of the data's second-order TTL (0 when it was off)."""
    if "ttl_quadratic_coefficients" not in measurements:
        return 0.0
    return float(measurements.attrs.get("ttl_quadratic_magnitude", 0.0))


def coefficients_of(measurements) -> np.ndarray | None:
    """``ttl_quadratic_coefficients`` of a measurement product as (mosa, direction, term) in
    ``labels.MOSAS`` order, or None when its second-order TTL was off."""
    if "ttl_quadratic_coefficients" not in measurements:
        return None
    q = measurements["ttl_quadratic_coefficients"].sel(mosa=list(labels.MOSAS)).transpose(
        "mosa", "direction", "quadratic_term").values
    if q.shape != (len(labels.MOSAS), len(DIRECTIONS), len(QUADRATIC_TERMS)):
        raise ValueError(f"measurements: ttl_quadratic_coefficients has shape {q.shape}, expected (6, 2, 3)")
    return q
