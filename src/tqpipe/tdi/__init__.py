r"""TDI engine of tqpipe (``docs/stages.md``, ``docs/clock.md``, ``docs/search.md``).

Public API
----------
* :class:`Combination` — measurement -> polynomial of operator chains; algebra, rotation,
  reflection, composition, virtual-photon-path strings.
* :func:`load_catalogue`, :data:`DEFAULT_CHANNELS`, :func:`from_paper` — the YAML catalogue
  (X, Y, Z; C3_12_r1..3, C3_14_r1..3, C28_16_r1..3; user-extendable).
* :func:`evaluate` — ``(values, valid_slice)`` of a combination on (batched) signals with
  time-varying delays; :func:`apply_polynomial` — one η polynomial (optionally times a
  chain, e.g. ``D_ij`` for TX angles) applied to a batch; :func:`apply_regressors` — all
  RX/TX regressors of a channel in one pass (:func:`regressor_rows`: the same into one array,
  in the caller's order); :class:`DelayModel`,
  :class:`ChainPlan` for reuse.
* :func:`eta_set`, :func:`on_carriers` — ξ/η from carrier ISI/TMI/RFI (eq:xi, eq:eta).
* :func:`clock_correction`, :func:`check_validity`, :class:`ClockInputs` — clock-noise correction (``docs/clock.md``).
* :func:`run_tdi`, :class:`TdiSettings` — the pipeline stage (xarray in, xarray out).

Conventions: phase in metres, LISA/pytdi sign, ``D_ij x(t) = x(t - d_ij(t))``, ``A_ij``
exact inverse of ``D_ji``, chains leftmost-outermost, invalid edges cut (never padded).
"""

import lazy_loader as _lazy

# the names load with their module on first use: the estimate and measurement jobs do without
# the clock correction and the TDI stage's modules
__getattr__, __dir__, __all__ = _lazy.attach(__name__, submodules=["catalogue", "clock", "combination", "delays", "evaluate", "fused", "intervar", "kernels", "nesting", "pipeline", "response", "rows", "search"], submod_attrs={
    "catalogue": ["DEFAULT_CHANNELS", "from_paper", "get", "load_catalogue"],
    "clock": ["ClockInputs", "check_validity", "clock_correction"],
    "combination": ["Combination"],
    "delays": ["ChainPlan", "DelayModel"],
    "evaluate": ["apply_polynomial", "apply_regressors", "evaluate", "evaluate_many", "plan", "regressor_rows"],
    "intervar": ["ETA_NAMES", "eta_combination", "eta_set", "on_carriers", "xi_combination"],
    "pipeline": ["TdiSettings", "run_tdi"],
})

# a function named as its module: bound now, or loading the module later would put the
# module under this name
from .evaluate import evaluate as _evaluate  # noqa: E402

evaluate = _evaluate
