"""The TTL regressors (48 linear, 36 more quadratic): measured DWS angles through a TDI combination as RX or TX terms."""

from __future__ import annotations

import logging

import numpy as np

from ..labels import MOSAS, reverse
from ..quadratic import QUADRATIC_TERMS, quadratic_signals
from ..tdi.delays import DelayModel
from ..tdi.evaluate import apply_regressors
from .band import _check_finite

log = logging.getLogger(__name__)

#: parameter layout, identical to ``ttl_coefficients`` of the measurement file
DIRECTIONS = ("rx", "tx")
ANGLES = ("eta", "phi")
TERMS = ("constant", "drift")
#: TTL models of ``estimation.model``: the paper's linear one, and linear + second order
MODELS = ("linear", "quadratic")


def check_model(model: str) -> str:
    """``model`` if it is one of :data:`MODELS`, else an error naming ``estimation.model``."""
    if model not in MODELS:
        raise ValueError(f"estimation.model must be one of {list(MODELS)}, got {model!r}")
    return model


def parameter_names(model: str = "linear") -> list[str]:
    """The parameter labels in storage order: the 48 linear ``{mosa}_{direction}_{angle}_{term}``,
    then for ``quadratic`` the 36 ``{mosa}_{direction}_{qterm}_quadratic`` (qterm in
    :data:`QUADRATIC_TERMS`, constant coefficients of the measured angles' products)."""
    names = [f"{m}_{d}_{a}_{t}" for m in MOSAS for d in DIRECTIONS for a in ANGLES for t in TERMS]
    if check_model(model) == "quadratic":
        names += [f"{m}_{d}_{q}_quadratic" for m in MOSAS for d in DIRECTIONS for q in QUADRATIC_TERMS]
    return names


def model_regressors(combination, eta: np.ndarray, phi: np.ndarray, dt: np.ndarray, delays: DelayModel,
                     order: int = 31, prefilter=None, model: str = "linear") -> tuple[np.ndarray, slice]:
    """The regressors of ``model`` in :func:`parameter_names` order: :func:`build_regressors`
    (linear: exactly that call), for ``quadratic`` followed by :func:`quadratic_regressors`
    on the same valid slice."""
    lin, valid = build_regressors(combination, eta, phi, dt, delays, order, prefilter=prefilter)
    if check_model(model) == "linear":
        return lin, valid
    quad, valid_q = quadratic_regressors(combination, eta, phi, delays, order, prefilter=prefilter)
    if valid_q != valid:
        raise RuntimeError(f"{combination.name}: linear and quadratic regressors on different samples "
                           f"({valid} vs {valid_q})")
    return np.concatenate([lin, quad], axis=-2), valid


def quadratic_regressors(combination, eta: np.ndarray, phi: np.ndarray, delays: DelayModel, order: int = 31,
                         weights: np.ndarray | None = None, prefilter=None) -> tuple[np.ndarray, slice]:
    r"""The 36 second-order regressors of ``combination``, (36, n_valid) or (S, 36, n_valid): the
    signals :math:`\eta_m^2, \varphi_m^2, \eta_m\varphi_m` per MOSA and direction through the
    channel as RX or TX terms, like :func:`build_regressors` (same arguments, no drift term)."""
    return _channel_regressors(combination, eta, phi, delays, order, weights, prefilter, quadratic_signals,
                               len(QUADRATIC_TERMS))


def build_regressors(combination, eta: np.ndarray, phi: np.ndarray, dt: np.ndarray, delays: DelayModel,
                     order: int = 31, weights: np.ndarray | None = None,
                     prefilter=None) -> tuple[np.ndarray, slice]:
    r"""The 48 TTL regressors of ``combination`` (an η-level TDI combination), shape (48, n_valid).

    A parameter (MOSA m, direction N, angle α, term τ) multiplies the signal
    :math:`s = \alpha_m\,(t-t_0)^{\tau}` (τ = 0 constant, 1 drift). An RX signal of MOSA ij
    enters :math:`\eta_{ij}` and meets only :math:`P_{ij}`; a TX signal of MOSA ji enters
    :math:`\eta_{ij}` after :math:`D_{ij}` and meets :math:`P_{ij}D_{ij}`. All signals go
    through the channel's chains in one pass. ``delays`` is the :class:`DelayModel` of the
    delays the data TDI used (its ``fs`` is the sampling rate).

    ``eta``/``phi`` may carry a leading axis of S angle sets (S, 6, n) — e.g. measured, true
    and redundant readouts — which share the interpolation weights; the result is then
    (S, 48, n_valid). With ``weights`` (48,) or (K, 48) the models :math:`\sum_p w_p r_p` are
    returned instead, (1, n_valid) or (K, n_valid): TDI is linear, so each η polynomial meets
    one weighted signal per model (the TTL estimate in a channel). That pass costs 12 signals
    per model against 48 for the regressors, so for more than 3 models θ·R is cheaper.

    ``prefilter`` (a :class:`tqpipe.phasemeter.PhasemeterFilter`) is the phasemeter's
    anti-aliasing filter: the measurements carry it, so each signal :math:`\alpha (t-t_0)^\tau`
    passes it before the channel (it loses ``half_length`` samples at each end; the returned
    slice still indexes the input grid).
    """
    dt = np.asarray(dt, dtype=float)
    return _channel_regressors(combination, eta, phi, delays, order, weights, prefilter,
                               lambda e, f: np.stack([e, e * dt, f, f * dt], axis=1), len(ANGLES) * len(TERMS))


def _channel_regressors(combination, eta, phi, delays, order, weights, prefilter, make, width):
    """Signals ``make(e, f)`` (S, width, n) of each MOSA's angles through ``combination`` as RX and
    TX terms: (S or 1, 12 width, n_valid), parameter p = (mosa·2 + direction)·width + term."""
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
    if not isinstance(delays, DelayModel):
        raise TypeError(f"delays must be a tqpipe.tdi.DelayModel, got {type(delays).__name__}")
    dm = delays
    lost = 0
    if prefilter is not None:
        lost = prefilter.half_length
        if n <= 2 * lost:
            raise ValueError(f"{n} samples are too few for the phasemeter filter ({2 * lost + 1} taps)")
        dm = dm.sliced(slice(lost, n - lost))
    index = {m: k for k, m in enumerate(MOSAS)}

    n_par = 12 * width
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
        s = make(e, f)  # (S, width (e.g. angle, term), n)
        if weights is None:
            s = s.reshape(width * n_sets, n)
        else:
            base = (k * 2 + DIRECTIONS.index(direction)) * width
            s = weights[:, base: base + width] @ s[0]  # (K, n)
        return s if prefilter is None else prefilter.apply(s)

    # one pass over the union of the channel's chains (one cached plan, one kernel per chain)
    rx = {ij: signals(ij, "rx") for ij in MOSAS if f"eta_{ij}" in combination.measurements}
    tx = {reverse(ij): signals(reverse(ij), "tx") for ij in rx}
    if not rx:
        raise ValueError(f"{combination.name}: no eta_ij measurement in the combination")
    vals, valid = apply_regressors(combination, rx, tx, dm, dm.fs, order)
    valid = slice(valid.start + lost, valid.stop + lost)
    if weights is not None:
        total = np.sum(list(vals.values()), axis=0)
        return total, valid
    out = np.zeros((n_sets, n_par, valid.stop - valid.start))
    for name, v in vals.items():
        direction, m = name.split("_")
        base = (index[m] * 2 + DIRECTIONS.index(direction)) * width
        out[:, base: base + width] = v.reshape(n_sets, width, -1)
    return (out[0] if single_set else out), valid


def weighted_sum(weights: np.ndarray, regressors: np.ndarray) -> np.ndarray:
    r"""Models :math:`\sum_p w_{kp} r_p`, (K, n) from ``weights`` (K, 48) and ``regressors`` (48, n).

    Summed over p in a fixed order, row by row: the bits of a model do not depend on K, on the
    other rows or on the BLAS and its threads (a matrix product's blocking does).
    """
    weights, regressors = np.atleast_2d(np.asarray(weights, dtype=float)), np.asarray(regressors, dtype=float)
    if weights.shape[1] != regressors.shape[0]:
        raise ValueError(f"weights {weights.shape} do not match regressors {regressors.shape}")
    out = np.zeros((weights.shape[0], regressors.shape[1]))
    for k, row in enumerate(weights):
        for p, w in enumerate(row):
            out[k] += w * regressors[p]
    return out
