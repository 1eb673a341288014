"""The TTL regressors (48 linear, 36 more quadratic): measured DWS angles through a TDI combination as RX or TX terms."""

from __future__ import annotations

import logging

import numpy as np

from ..labels import MOSAS, reverse
from ..ttl import QUADRATIC_TERMS, quadratic_signals
from ..tdi.delays import DelayModel
from ..tdi.evaluate import regressor_rows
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


class FilteredAngles:
    r"""Angle sets and the signals of the TTL model per MOSA after the phasemeter filter, each
    filtered once and shared by every channel, rotation and direction that reads it.

    ``sets`` maps a name (e.g. ``measured``, ``true``) to (eta, phi), each (6, n) rad; ``dt``
    (n,) is :math:`t - t_0` of the drift terms; ``prefilter`` is the phasemeter's
    anti-aliasing filter (:class:`tqpipe.physics.phasemeter.PhasemeterFilter`) or None. The linear
    signals of a MOSA are :math:`(F\eta, F\varphi)` (F the prefilter); their drift terms
    :math:`F(\alpha\,dt)` are taken as :math:`dt\,F\alpha` (:attr:`dt_filtered`; F is flat
    in its pass band, so the two differ only in its transition band, above 1 Hz) and go through
    a channel with the signals (``docs/estimation.md``). The quadratic signals are
    :func:`tqpipe.ttl.quadratic_signals`.
    """

    def __init__(self, sets: dict[str, tuple[np.ndarray, np.ndarray]], dt: np.ndarray, prefilter=None):
        if not sets:
            raise ValueError("FilteredAngles needs at least one angle set")
        self.sets = {}
        for kind, (eta, phi) in sets.items():
            eta, phi = np.asarray(eta, dtype=float), np.asarray(phi, dtype=float)
            for name, arr in (("eta", eta), ("phi", phi)):
                if arr.shape != eta.shape or arr.ndim != 2 or arr.shape[0] != len(MOSAS):
                    raise ValueError(f"DWS {name} angles ({kind}) must be (6, n), got {arr.shape}")
                _check_finite(f"DWS {name} angles ({kind})", arr)
            self.sets[kind] = (eta, phi)
        self.n = next(iter(self.sets.values()))[0].shape[-1]
        if any(e.shape[-1] != self.n for e, _ in self.sets.values()):
            raise ValueError("every angle set must have the same number of samples")
        self.dt = np.asarray(dt, dtype=float)
        if self.dt.shape != (self.n,):
            raise ValueError(f"dt must be ({self.n},), got {self.dt.shape}")
        self.prefilter = prefilter
        self.lost = 0 if prefilter is None else prefilter.half_length
        #: dt on the filtered signals' samples
        self.dt_filtered = self.dt[self.lost: self.n - self.lost]
        if prefilter is not None and self.n <= 2 * self.lost:
            raise ValueError(f"{self.n} samples are too few for the phasemeter filter ({2 * self.lost + 1} taps)")
        self._cache: dict[tuple[str, str, int], np.ndarray] = {}

    def signals(self, kind: str, part: str, mosa: int) -> np.ndarray:
        """The filtered signals (width, n - 2 lost) of MOSA index ``mosa`` for ``part``
        (``linear``: width 2, η and φ; ``quadratic``: width 3)."""
        key = (kind, part, mosa)
        if key not in self._cache:
            e, f = self.sets[kind][0][mosa], self.sets[kind][1][mosa]
            raw = np.stack([e, f]) if part == "linear" else quadratic_signals(e, f)
            self._cache[key] = raw if self.prefilter is None else self.prefilter.apply(raw)
        return self._cache[key]

    def release(self, kinds) -> None:
        """Drop the cached signals of ``kinds`` (their regressors are built)."""
        for key in [k for k in self._cache if k[0] in set(kinds)]:
            del self._cache[key]


def channel_regressors(combination, angles: FilteredAngles, kinds, delays: DelayModel, order: int = 31,
                       model: str = "linear", weights: np.ndarray | None = None, separate: bool = False
                       ) -> tuple[np.ndarray | list[np.ndarray], slice]:
    r"""The regressors of ``model`` (:func:`parameter_names` order) of the angle sets ``kinds``
    of ``angles`` through ``combination``: (S, P, n_valid) for S kinds, one pass sharing the
    interpolation weights (``separate``, S > 1: a list of S separate (P, n_valid) arrays, each
    freed on its own, the same bits); with ``weights`` (P,) or (K, P) and one kind, the models
    :math:`\sum_p w_p r_p` (K, n_valid) instead (see :func:`build_regressors`)."""
    kinds = list(kinds)
    split = len(kinds) if separate and weights is None else 1
    lin_w = quad_w = weights
    n_lin = 12 * len(ANGLES) * len(TERMS)
    if weights is not None and check_model(model) == "quadratic":
        w = np.atleast_2d(np.asarray(weights, dtype=float))
        lin_w, quad_w = w[:, :n_lin], w[:, n_lin:]
    lin, valid = _channel_regressors(combination, angles, kinds, delays, order, lin_w, "linear",
                                     len(ANGLES) * len(TERMS), split)
    if check_model(model) == "linear":
        return lin, valid
    quad, valid_q = _channel_regressors(combination, angles, kinds, delays, order, quad_w, "quadratic",
                                        len(QUADRATIC_TERMS), split)
    if valid_q != valid:
        raise RuntimeError(f"{combination.name}: linear and quadratic regressors on different samples "
                           f"({valid} vs {valid_q})")
    if weights is not None:
        return lin + quad, valid
    if split > 1:
        return [np.concatenate([a, b]) for a, b in zip(lin, quad)], valid
    return np.concatenate([lin, quad], axis=-2), valid


def _as_angles(eta, phi, dt, prefilter) -> tuple[FilteredAngles, list[str], bool]:
    """(6, n) or (S, 6, n) angle arrays as a :class:`FilteredAngles` of S sets."""
    eta, phi = np.asarray(eta, dtype=float), np.asarray(phi, dtype=float)
    single = eta.ndim == 2
    eta, phi = (eta[None], phi[None]) if single else (eta, phi)
    if eta.ndim != 3 or phi.shape != eta.shape:
        raise ValueError(f"DWS angles must be (6, n) or (S, 6, n), got {eta.shape} and {phi.shape}")
    n = eta.shape[-1]
    dt = np.zeros(n) if dt is None else dt
    kinds = [str(k) for k in range(eta.shape[0])]
    return FilteredAngles({k: (eta[i], phi[i]) for i, k in enumerate(kinds)}, dt, prefilter), kinds, single


def model_regressors(combination, eta: np.ndarray, phi: np.ndarray, dt: np.ndarray, delays: DelayModel,
                     order: int = 31, prefilter=None, model: str = "linear") -> tuple[np.ndarray, slice]:
    """The regressors of ``model`` in :func:`parameter_names` order: :func:`build_regressors`
    (linear: exactly that call), for ``quadratic`` followed by :func:`quadratic_regressors`
    on the same valid slice."""
    angles, kinds, single = _as_angles(eta, phi, dt, prefilter)
    out, valid = channel_regressors(combination, angles, kinds, delays, order, model)
    return (out[0] if single else out), valid


def quadratic_regressors(combination, eta: np.ndarray, phi: np.ndarray, delays: DelayModel, order: int = 31,
                         weights: np.ndarray | None = None, prefilter=None) -> tuple[np.ndarray, slice]:
    r"""The 36 second-order regressors of ``combination``, (36, n_valid) or (S, 36, n_valid): the
    signals :math:`\eta_m^2, \varphi_m^2, \eta_m\varphi_m` per MOSA and direction through the
    channel as RX or TX terms, like :func:`build_regressors` (same arguments, no drift term)."""
    angles, kinds, single = _as_angles(eta, phi, None, prefilter)
    out, valid = _channel_regressors(combination, angles, kinds, delays, order, weights, "quadratic",
                                     len(QUADRATIC_TERMS))
    return (out[0] if single and weights is None else out), valid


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

    ``prefilter`` (a :class:`tqpipe.physics.phasemeter.PhasemeterFilter`) is the phasemeter's
    anti-aliasing filter: the measurements carry it, so each signal passes it before the channel
    (it loses ``half_length`` samples at each end; the returned slice still indexes the input
    grid). :class:`FilteredAngles` with :func:`channel_regressors` does the same and filters each
    set once for many channels. Only α is filtered and pushed through the chains: a chain c of
    delay :math:`\tau_c` takes the drift signal to :math:`(t - t_0 - \tau_c)\,D_c F\alpha`
    (``drift`` of :func:`tqpipe.tdi.regressor_rows`), half the interpolation work, within the
    measured bound of ``docs/estimation.md`` of filtering and shifting :math:`\alpha\,(t-t_0)`.
    """
    angles, kinds, single = _as_angles(eta, phi, dt, prefilter)
    out, valid = _channel_regressors(combination, angles, kinds, delays, order, weights, "linear",
                                     len(ANGLES) * len(TERMS))
    return (out[0] if single and weights is None else out), valid


def _channel_regressors(combination, angles: FilteredAngles, kinds, delays, order, weights, part, width, split=1):
    """Signals ``part`` of each MOSA's angles through ``combination`` as RX and TX terms, ``width``
    parameters per MOSA and direction (linear: 4, from the 2 filtered angles and their drift
    rows): (S, 12 width, n_valid) (or (K, n_valid) with ``weights``; with ``split`` = S a list of
    S separate arrays), parameter p = (mosa·2 + direction)·width + term."""
    if not isinstance(delays, DelayModel):
        raise TypeError(f"delays must be a tqpipe.tdi.DelayModel, got {type(delays).__name__}")
    kinds = list(kinds)
    n_sets, lost, n = len(kinds), angles.lost, angles.n
    dm = delays.sliced(slice(lost, n - lost)) if lost else delays
    index = {m: k for k, m in enumerate(MOSAS)}
    n_par = 12 * width
    if weights is not None:
        weights = np.atleast_2d(np.asarray(weights, dtype=float))
        if weights.ndim != 2 or weights.shape[1] != n_par or n_sets != 1:
            raise ValueError(f"weights must have shape ({n_par},) or (K, {n_par}) with one angle set, "
                             f"got {weights.shape} and {n_sets} set(s)")

    present = [ij for ij in MOSAS if f"eta_{ij}" in combination.measurements]
    if not present:
        raise ValueError(f"{combination.name}: no eta_ij measurement in the combination")
    drift = None
    if weights is None:
        # the items in the parameters' order (sets, then MOSA and direction): the pass writes
        # (S, 12 width, n_valid) in place; a MOSA whose η is absent gets zero rows
        items = [(m, d, angles.signals(kind, part, index[m])) for kind in kinds for m in MOSAS for d in DIRECTIONS]
        if part == "linear":  # η, φ -> (η, η dt, φ, φ dt): TERMS inside ANGLES
            drift = (angles.dt_filtered, [0, 2], [1, 3], width)
    else:  # (K, n) per item: its signals weighted; the models are the sum over the items in this order
        k_models = weights.shape[0]

        def weighted(m: str, direction: str) -> np.ndarray:
            base = (index[m] * 2 + DIRECTIONS.index(direction)) * width
            signals = angles.signals(kinds[0], part, index[m])
            if part != "linear":
                return weights[:, base: base + width] @ signals
            # the constant terms' model and the drift terms' (times dt in the pass), (2K, n)
            return np.concatenate([weights[:, base: base + width: 2] @ signals,
                                   weights[:, base + 1: base + width: 2] @ signals])

        items = ([(ij, "rx", weighted(ij, "rx")) for ij in present]
                 + [(reverse(ij), "tx", weighted(reverse(ij), "tx")) for ij in present])
        if part == "linear":
            models = list(range(k_models))
            drift = (angles.dt_filtered, models + [-1] * k_models, [-1] * k_models + models, k_models)
    out, valid = regressor_rows(combination, items, dm, dm.fs, order, drift=drift, split=split)
    valid = slice(valid.start + lost, valid.stop + lost)
    if weights is not None:
        return np.sum(out.reshape(len(items), weights.shape[0], -1), axis=0), valid
    return (out if split > 1 else out.reshape(n_sets, n_par, -1)), valid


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
