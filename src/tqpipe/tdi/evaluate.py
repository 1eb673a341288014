r"""Evaluate combinations on sampled data: :math:`X[n] = \sum_m \sum_k c_{mk} (\Pi_{mk} y_m)[n]`.

Signals are arrays on the grid of the delays (``ltt`` shaped (6, n), same ``fs``); a
leading batch axis is allowed, ``(B, n)``, and every chain's Lagrange weights are computed
once and applied to all B rows.  Results cover the valid range only — a ``slice`` into
the input grid is returned beside them (nothing is zero-padded).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .combination import Chain, Combination, Polynomial, parse_chain
from .delays import ChainPlan, DelayModel
from .kernels import _all_finite


def as_delay_model(ltt, fs: float, delay_order: int = 5, n: int | None = None) -> DelayModel:
    """``ltt`` as a :class:`DelayModel` (passes a DelayModel through, checking ``fs``)."""
    if isinstance(ltt, DelayModel):
        if fs is not None and abs(float(fs) - ltt.fs) > 1e-12 * ltt.fs:
            raise ValueError(f"fs={fs} differs from the delay model's fs={ltt.fs}")
        return ltt
    return DelayModel(ltt, fs, delay_order=delay_order, n=n)


def _signals(combination: Combination, measurements, names: Sequence[str] | None, n: int
             ) -> tuple[dict[str, np.ndarray], bool]:
    """Measurement name -> (B, n) float64 array; and whether the input had no batch axis."""
    if isinstance(measurements, Mapping):
        src = measurements
    else:
        arr = np.asarray(measurements)
        if names is None:
            raise ValueError("measurements given as an array need `names` (one per leading row)")
        if arr.shape[0] != len(names):
            raise ValueError(f"measurements array has {arr.shape[0]} rows but {len(names)} names")
        src = {nm: arr[k] for k, nm in enumerate(names)}
    missing = [m for m in combination.measurements if m not in src]
    if missing:
        raise ValueError(f"{combination.name or 'combination'} needs measurements {missing} "
                         f"that are not given (have {sorted(src)})")
    out: dict[str, np.ndarray] = {}
    squeeze = None
    batch = None
    for m in combination.measurements:
        a = np.asarray(src[m], dtype=float)
        if a.ndim not in (1, 2):
            raise ValueError(f"measurement {m!r} must be (n,) or (batch, n), got shape {a.shape}")
        sq = a.ndim == 1
        a2 = a[None] if sq else a
        if a2.shape[1] != n:
            raise ValueError(f"measurement {m!r} has {a2.shape[1]} samples, the delays have {n}")
        if squeeze is None:
            squeeze, batch = sq, a2.shape[0]
        elif a2.shape[0] != batch:
            raise ValueError(f"measurement {m!r} has batch size {a2.shape[0]}, others {batch}")
        if not _all_finite(a2):
            raise ValueError(f"measurement {m!r} contains NaN or inf")
        out[m] = np.ascontiguousarray(a2)
    return out, bool(squeeze)


def plan(combination: Combination, ltt, fs: float | None = None, order: int = 31, *,
         delay_order: int = 5) -> ChainPlan:
    """Shifts and valid range of ``combination`` for these delays (reusable)."""
    dm = as_delay_model(ltt, fs, delay_order)
    return ChainPlan(combination.chains, dm, order=order, label=combination.name or "combination")


def evaluate(combination: Combination, measurements, ltt, fs: float | None = None, order: int = 31, *,
             names: Sequence[str] | None = None, delay_order: int = 5,
             chain_plan: ChainPlan | None = None) -> tuple[np.ndarray, slice]:
    r"""Evaluate ``combination`` on ``measurements``.

    Parameters
    ----------
    combination
        :class:`Combination` (keys = measurement names).
    measurements
        Mapping name -> (n,) or (B, n) array, or an array (M, n) / (M, B, n) with ``names``.
    ltt
        Delays (6, n) in ``labels.LINKS`` order [s], or a :class:`DelayModel`.
    fs
        Sampling rate [Hz].
    order
        Odd Lagrange order of the signal interpolation (default 31).

    Returns
    -------
    values, valid
        ``values`` (n_valid,) or (B, n_valid); ``valid`` the slice of the input grid they
        cover.
    """
    dm = as_delay_model(ltt, fs, delay_order)
    sig, squeeze = _signals(combination, measurements, names, dm.n)
    p = chain_plan or ChainPlan(combination.chains, dm, order=order, label=combination.name or "combination")
    batch = next(iter(sig.values())).shape[0] if sig else 1
    terms: dict[Chain, list[tuple[np.ndarray, float]]] = {}
    for m, poly in combination.items():
        for ch, c in poly.items():
            terms.setdefault(ch, []).append((sig[m], c))
    out = p.apply(terms, batch)
    return (out[0] if squeeze else out), p.valid


def evaluate_many(combinations: Mapping[str, Combination], measurements, ltt, fs: float | None = None,
                  order: int = 31, *, names: Sequence[str] | None = None, delay_order: int = 5,
                  common_range: bool = True) -> tuple[dict[str, np.ndarray], slice | dict[str, slice]]:
    """Evaluate several combinations sharing one delay model (advancements solved once).

    With ``common_range`` every result is cut to the intersection of the valid ranges and
    one slice is returned; otherwise a slice per combination.
    """
    dm = as_delay_model(ltt, fs, delay_order)
    vals, slices = {}, {}
    for name, comb in combinations.items():
        comb = comb if comb.name else comb.with_name(name)
        vals[name], slices[name] = evaluate(comb, measurements, dm, None, order, names=names)
    if not common_range or not vals:
        return vals, slices
    start = max(s.start for s in slices.values())
    stop = min(s.stop for s in slices.values())
    if stop <= start:
        raise ValueError("combinations have no common valid range")
    out = {k: v[..., start - slices[k].start: stop - slices[k].start] for k, v in vals.items()}
    return out, slice(start, stop)


def apply_polynomial(polynomial: Mapping[Sequence[str], float] | Polynomial, signals: np.ndarray, ltt,
                     fs: float | None = None, order: int = 31, *, append: Sequence[str] = (),
                     delay_order: int = 5, chain_plan: ChainPlan | None = None) -> tuple[np.ndarray, slice]:
    r"""Apply one polynomial :math:`P` (optionally :math:`P\,\Pi_{\rm append}`) to a batch.

    The estimator's view: an RX angle of MOSA ij meets only :math:`P_{ij}` and a TX angle of
    MOSA ji meets :math:`P_{ij} D_{ij}` — pass ``combination.polynomial("eta_ij")`` and
    ``append=["D_ij"]``.  ``signals`` is (n,) or (B, n); returns (values, valid slice).
    """
    post = parse_chain(append)
    poly = {parse_chain(c) + post: float(v) for c, v in dict(polynomial).items()}
    comb = Combination({"x": poly}, name="polynomial")
    return evaluate(comb, {"x": signals}, ltt, fs, order, delay_order=delay_order, chain_plan=chain_plan)


def apply_regressors(combination: Combination, rx: Mapping[str, np.ndarray], tx: Mapping[str, np.ndarray],
                     ltt, fs: float | None = None, order: int = 31, *, delay_order: int = 5
                     ) -> tuple[dict[str, np.ndarray], slice]:
    r"""Push angle regressors through a combination in one pass (one plan, one kernel per chain).

    ``rx[ij]`` (B, n): signals entering :math:`\eta_{ij}` directly (RX angles of MOSA ij),
    they meet :math:`P_{ij}`; ``tx[ji]`` (B, n): TX angles of MOSA ji, which reach
    :math:`\eta_{ij}` delayed, they meet :math:`P_{ij} D_{ij}`.  Returns
    ``({"rx_ij": (B, n_valid), "tx_ji": (B, n_valid)}, valid)``; a MOSA whose η is absent
    from the combination gives zeros.
    """
    items = [(k, "rx", v) for k, v in rx.items()] + [(k, "tx", v) for k, v in tx.items()]
    out, valid = regressor_rows(combination, items, ltt, fs, order, delay_order=delay_order)
    width = out.shape[0] // max(len(items), 1)
    return {f"{d}_{k}": out[j * width:(j + 1) * width] for j, (k, d, _) in enumerate(items)}, valid


def regressor_rows(combination: Combination, items: Sequence[tuple[str, str, np.ndarray]], ltt,
                   fs: float | None = None, order: int = 31, *, delay_order: int = 5,
                   drift: tuple[np.ndarray, Sequence[int], Sequence[int], int] | None = None,
                   split: int = 1) -> tuple[np.ndarray | list[np.ndarray], slice]:
    r"""Angle signals through a combination in one pass, written into one array in ``items`` order.

    ``items`` lists ``(mosa, direction, signals)`` with ``signals`` (B, n), the same B for
    all: direction ``"rx"``, MOSA ij: they enter :math:`\eta_{ij}` directly and meet
    :math:`P_{ij}`; ``"tx"``, MOSA ji: they reach :math:`\eta_{ij}` after :math:`D_{ij}` and
    meet :math:`P_{ij} D_{ij}`.  Returns (len(items) B, n_valid), item k in rows k B … (k + 1) B - 1
    (zeros where its η is absent from the combination), and the valid slice.  Callers that lay
    the items out in their own order get their result without a copy.

    ``drift = (dt, const, drift_rows, out_width)`` (``dt`` (n,) s): each item takes
    ``out_width`` output rows instead of B; its signal row b adds, through each chain c, to row
    ``const[b]`` and, times :math:`dt - \tau_c`, to row ``drift_rows[b]`` (negative: none).
    Through a chain of delay :math:`\tau_c` the signal :math:`x\,dt` is :math:`(dt -
    \tau_c)\,D_c x`: its drift rows without passing x·dt.

    ``split`` > 1: the rows in ``split`` separate arrays of consecutive items (e.g. one per angle
    set), each freed on its own, the same bits as the one array.
    """
    dm = as_delay_model(ltt, fs, delay_order)
    chains: set[Chain] = set()
    arrays, polys = [], []
    for mosa, direction, src in items:
        if direction not in ("rx", "tx"):
            raise ValueError(f"regressor {mosa!r}: direction must be 'rx' or 'tx', got {direction!r}")
        ij = mosa[::-1] if direction == "tx" else mosa
        poly = combination.polynomial(f"eta_{ij}")
        if direction == "tx":
            poly = {c + (f"D_{ij}",): v for c, v in poly.items()}
        x = np.asarray(src, dtype=float)
        x = x[None] if x.ndim == 1 else x
        if x.shape[-1] != dm.n:
            raise ValueError(f"regressor {mosa!r} has {x.shape[-1]} samples, the delays have {dm.n}")
        if not np.all(np.isfinite(x)):
            raise ValueError(f"regressor {mosa!r} contains NaN or inf")
        arrays.append(np.ascontiguousarray(x))
        polys.append(poly)
        chains |= set(poly)
    p = ChainPlan(chains or {()}, dm, order=order, label=f"regressors of {combination.name or 'combination'}")
    widths = {x.shape[0] for x in arrays}
    if len(widths) != 1:
        raise ValueError(f"regressors must all have the same number of rows, got {sorted(widths)}")
    width = widths.pop()
    out_width = width if drift is None else int(drift[3])
    if drift is not None and np.shape(drift[0]) != (dm.n,):
        raise ValueError(f"drift: dt has shape {np.shape(drift[0])}, the delays have {dm.n} samples")
    blocks: dict[Chain, list[tuple[int, float, int]]] = {}
    for k, poly in enumerate(polys):
        for c, v in poly.items():
            blocks.setdefault(c, []).append((k, float(v), k * out_width))
    offsets = None if drift is None else (np.asarray(drift[0], dtype=float), list(drift[1]), list(drift[2]))
    return p.apply_rows(blocks, arrays, width, out_width * len(items), offsets, split), p.valid
