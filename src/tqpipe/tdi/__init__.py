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

from .catalogue import DEFAULT_CHANNELS, from_paper, get, load_catalogue
from .clock import ClockInputs, check_validity, clock_correction
from .combination import Combination
from .delays import ChainPlan, DelayModel
from .evaluate import apply_polynomial, apply_regressors, evaluate, evaluate_many, plan, regressor_rows
from .intervar import ETA_NAMES, eta_combination, eta_set, on_carriers, xi_combination
from .pipeline import TdiSettings, run_tdi

__all__ = [
    "Combination", "load_catalogue", "get", "from_paper", "DEFAULT_CHANNELS",
    "evaluate", "evaluate_many", "apply_polynomial", "apply_regressors", "regressor_rows", "plan", "DelayModel", "ChainPlan",
    "ETA_NAMES", "eta_set", "eta_combination", "xi_combination", "on_carriers",
    "ClockInputs", "check_validity", "clock_correction", "run_tdi", "TdiSettings",
]
