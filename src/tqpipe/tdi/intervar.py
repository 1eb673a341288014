r"""Intermediary variables ξ and η from carrier ISI, TMI and RFI (paper eq:xi, eq:eta).

tqpipe sign (LISA/pytdi; phase as optical path length in metres, ``docs/conventions.md``):
``isi_ij = D_ij p_ji - p_ij + …``, ``rfi_ij = tmi_ij = p_ik - p_ij + …``.  Then

.. math::

    \xi_{ij} &= \mathrm{isi}_{ij} + \tfrac12(\mathrm{rfi}_{ij} - \mathrm{tmi}_{ij})
               + \tfrac12 D_{ij}(\mathrm{rfi}_{ji} - \mathrm{tmi}_{ji}), \\
    \eta_{ij} &= \xi_{ij} + \tfrac12 D_{ij}(\mathrm{rfi}_{ji} - \mathrm{rfi}_{jk})
               \quad\text{(left MOSA ij)}, \\
    \eta_{ik} &= \xi_{ik} + \tfrac12(\mathrm{rfi}_{ij} - \mathrm{rfi}_{ik})
               \quad\text{(right MOSA ik)},

so that :math:`\eta_{ij} = D_{ij} p_j - p_i` with :math:`p_i` the left laser of spacecraft
i.  The paper's eq:xi/eq:eta are the same with every measurement negated (its
:math:`\nu_j/\nu_i` factor is 1 in length units).  These match pytdi's ``XI_SET`` and
``ETA_SET`` (checked in the tests).
"""

from __future__ import annotations

from .. import labels
from .combination import Combination

#: η names in the MOSAS order
ETA_NAMES: tuple[str, ...] = tuple(f"eta_{m}" for m in labels.MOSAS)
#: raw carrier measurements the η need
CARRIER_NAMES: tuple[str, ...] = tuple(f"{kind}_{m}" for kind in ("isi", "tmi", "rfi") for m in labels.MOSAS)


def xi_combination(mosa: str) -> Combination:
    r""":math:`\xi_{ij}` as a combination of ``isi_*``, ``rfi_*``, ``tmi_*``."""
    ij = labels.check_link(mosa)
    ji = labels.reverse(ij)
    d = [f"D_{ij}"]
    return Combination({
        f"isi_{ij}": [(1.0, [])],
        f"rfi_{ij}": [(0.5, [])],
        f"tmi_{ij}": [(-0.5, [])],
        f"rfi_{ji}": [(0.5, d)],
        f"tmi_{ji}": [(-0.5, d)],
    }, name=f"xi_{ij}")


def eta_combination(mosa: str) -> Combination:
    r""":math:`\eta_{ij}` (eq:eta in tqpipe sign) on the carrier measurements."""
    m = labels.check_link(mosa)
    xi = xi_combination(m)
    if labels.is_left(m):
        ji = labels.reverse(m)
        jk = labels.adjacent_mosa(ji)
        fix = Combination({f"rfi_{ji}": [(0.5, [f"D_{m}"])], f"rfi_{jk}": [(-0.5, [f"D_{m}"])]})
    else:
        ij = labels.adjacent_mosa(m)
        fix = Combination({f"rfi_{ij}": [(0.5, [])], f"rfi_{m}": [(-0.5, [])]})
    return (xi + fix).with_name(f"eta_{m}")


def eta_set() -> dict[str, Combination]:
    """``{"eta_12": η_12 combination, …}`` for composing with η-level combinations."""
    return {f"eta_{m}": eta_combination(m) for m in labels.MOSAS}


def xi_set() -> dict[str, Combination]:
    """``{"xi_12": ξ_12 combination, …}``."""
    return {f"xi_{m}": xi_combination(m) for m in labels.MOSAS}


def on_carriers(combination: Combination) -> Combination:
    """An η-level combination composed with :func:`eta_set` (one interpolation per chain)."""
    out = combination.compose(eta_set()).simplified()
    return out.with_name(combination.name)
