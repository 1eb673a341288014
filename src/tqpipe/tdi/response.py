r"""Frequency response of a TDI combination with constant delays.

A combination is :math:`X = \sum_m P_m y_m` with :math:`P_m = \sum_n c_{mn}\Pi_{mn}`. With
constant delays every chain is a pure time shift, :math:`\Pi \to e^{-2\pi i f\tau(\Pi)}`, with

.. math:: \tau(\Pi) = \sum_{D_{xy}\in\Pi} d_{xy} - \sum_{A_{xy}\in\Pi} d_{yx}

(an advancement :math:`A_{xy}` is the exact inverse of :math:`D_{yx}`, hence the negative
shift), so :math:`\hat P_m(f) = \sum_n c_{mn}\, e^{-2\pi i f \tau(\Pi_{mn})}`.

Mutually independent noises :math:`n_m` of PSD :math:`S(f)` in the measurements ``names``
reach the combination with the power transfer

.. math:: |H(f)|^2 = \sum_{m\in\mathrm{names}} |\hat P_m(f)|^2,\qquad S_X = |H|^2 S.

The delays are the orbit's mean delays: over a day they change by at most ~0.14 %, which
moves a transfer null by the same fraction of its frequency.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from .. import labels
from .combination import Combination, split_operator

log = logging.getLogger(__name__)


def constant_delays(delays: Any) -> dict[str, float]:
    """Link -> constant delay (s) from a float (equal arms), a mapping, or (6, n) samples
    (their time average, ``labels.LINKS`` order)."""
    if isinstance(delays, Mapping):
        missing = [link for link in labels.LINKS if link not in delays]
        if missing:
            raise ValueError(f"constant delays lack links {missing}")
        return {link: float(delays[link]) for link in labels.LINKS}
    arr = np.asarray(delays, dtype=float)
    if arr.ndim == 0:
        return {link: float(arr) for link in labels.LINKS}
    if arr.shape[0] != 6:
        raise ValueError(f"delays must be a scalar, a mapping or shaped (6, ...), got {arr.shape}")
    flat = arr.reshape(6, -1).mean(axis=1)
    return {link: float(v) for link, v in zip(labels.LINKS, flat)}


def chain_delay(chain: Sequence[str], delays: Mapping[str, float]) -> float:
    """Total time shift τ of a chain with constant delays (advancements negative)."""
    tau = 0.0
    for op in chain:
        kind, link = split_operator(op)
        tau += delays[link] if kind == "D" else -delays[link[::-1]]
    return tau


def polynomial_response(poly: Mapping[tuple[str, ...], float], f: np.ndarray,
                        delays: Mapping[str, float]) -> np.ndarray:
    r""":math:`\sum_n c_n e^{-2\pi i f \tau_n}` (complex, same shape as f)."""
    f = np.asarray(f, dtype=float)
    out = np.zeros(f.shape, dtype=complex)
    for chain, c in poly.items():
        out += c * np.exp(-2j * np.pi * f * chain_delay(chain, delays))
    return out


def combination_response(combination: Combination, f: np.ndarray, delays: Any) -> dict[str, np.ndarray]:
    """Complex constant-delay response of every measurement of ``combination``."""
    d = constant_delays(delays)
    return {m: polynomial_response(p, f, d) for m, p in combination.items()}


def equal_arm_transfer(combination: Combination, f: np.ndarray, delay: float) -> dict[str, np.ndarray]:
    r"""|P_m(f)| per measurement with all six delays equal to ``delay`` (s)."""
    return {m: np.abs(v) for m, v in combination_response(combination, f, float(delay)).items()}


def independent_noise_power(combination: Combination, f: np.ndarray, delays: Any,
                            names: Iterable[str] | None = None) -> np.ndarray:
    r""":math:`\sum_m |\hat P_m(f)|^2` over ``names`` (default the six η): the PSD the combination
    gives for unit-PSD independent noise in each of those measurements."""
    names = [f"eta_{m}" for m in labels.MOSAS] if names is None else list(names)
    response = combination_response(combination, f, delays)
    power = np.zeros(np.shape(f))
    for name in names:
        if name in response:
            power += np.abs(response[name]) ** 2
    return power
