r"""TTL subtraction in X, Y, Z (``docs/estimation.md``, paper eq:deltaX_corr^TTL).

With estimates :math:`\hat C` from a null channel and the regressors :math:`\hat X_p` built
from the *measured* DWS angles through X,

.. math:: \hat X^{\rm TTL} = \sum_p \hat C_p \hat X_p,\qquad
          \delta X^{\rm TTL} = X^{\rm TTL} - \hat X^{\rm TTL},

where :math:`X^{\rm TTL}` is X of the true TTL contributions (``ttl_true`` of the
measurement file, which enter η with weight +1). X after subtraction is
:math:`X - \hat X^{\rm TTL}`.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .. import labels


def eta_signals(series: np.ndarray) -> dict[str, np.ndarray]:
    """(6, n) rows in MOSA order -> ``{"eta_12": row, …}``."""
    return {f"eta_{m}": np.asarray(series[k]) for k, m in enumerate(labels.MOSAS)}


def tdi_of_eta(combinations: Mapping, eta: np.ndarray, delays, fs: float, order: int
               ) -> dict[str, tuple[np.ndarray, slice]]:
    """Each η-level combination evaluated on η = ``eta`` (6, n)."""
    from ..tdi.evaluate import evaluate  # here: the figure jobs import this module, never the kernels
    sig = eta_signals(eta)
    return {name: evaluate(comb, sig, delays, fs, order) for name, comb in combinations.items()}


def align(series: Mapping[str, tuple[np.ndarray, slice]], offset: int = 0) -> tuple[dict[str, np.ndarray], slice]:
    """Cut (values, slice) pairs to their common range; ``offset`` shifts every slice."""
    start = max(sl.start for _, sl in series.values())
    stop = min(sl.stop for _, sl in series.values())
    if stop <= start:
        raise ValueError("no common valid range between the TDI outputs")
    out = {k: v[..., start - sl.start: stop - sl.start] for k, (v, sl) in series.items()}
    return out, slice(start + offset, stop + offset)


def add_aligned(a: tuple[np.ndarray, slice], b: tuple[np.ndarray, slice]) -> tuple[np.ndarray, slice]:
    """The sum of two (values, slice) series on their common range."""
    common, sl = align({"a": a, "b": b})
    return common["a"] + common["b"], sl
