r"""Delay algebra of combinations: commuting forms, exact laser content and exact shift matches.

Walk classes are grouped by their *commuting form* (six Laurent polynomials in the six
delays, modulo relabelling, sign and a monomial = overall time shift).
"""

from __future__ import annotations

import logging
from collections import defaultdict
from collections.abc import Sequence

from ..combination import Combination, inverse_operator, simplify_chain, split_operator
from .walks import LINK_INDEX as _LINK_INDEX

logger = logging.getLogger(__name__)

Laurent = dict[tuple[int, ...], float]

def _op_exponents(op: str) -> tuple[int, str]:
    kind, link = split_operator(op)
    return (+1, link) if kind == "D" else (-1, link[::-1])


def commuting_polynomials(comb: Combination) -> dict[str, Laurent]:
    """Each η polynomial for commuting delays: exponent vector (``labels.LINKS``) -> coefficient."""
    out: dict[str, Laurent] = {}
    for m, poly in comb.items():
        acc: Laurent = {}
        for chain, c in poly.items():
            e = [0] * 6
            for op in chain:
                w, link = _op_exponents(op)
                e[_LINK_INDEX[link]] += w
            k = tuple(e)
            acc[k] = acc.get(k, 0.0) + c
        acc = {k: v for k, v in acc.items() if v != 0.0}
        if acc:
            out[m] = acc
    return out


def commuting_laser_content(comb: Combination) -> dict[tuple[str, tuple[int, ...]], float]:
    r"""Laser content for commuting delays, exact: :math:`\sum_{ij} P_{ij}(D_{ij} p_j - p_i)`.

    Returns the nonzero coefficients of (laser p_s, delay monomial); empty means the
    combination cancels laser noise exactly for commuting (unequal, d_ij ≠ d_ji) delays.
    Only η measurements are allowed.
    """
    acc: dict[tuple[str, tuple[int, ...]], float] = defaultdict(float)
    for m, poly in commuting_polynomials(comb).items():
        if not m.startswith("eta_"):
            raise ValueError(f"commuting_laser_content needs eta measurements, got {m!r}")
        ij = m[-2:]
        k = _LINK_INDEX[ij]
        for e, c in poly.items():
            e2 = list(e)
            e2[k] += 1
            acc[(ij[1], tuple(e2))] += c
            acc[(ij[0], e)] -= c
    return {k: v for k, v in acc.items() if abs(v) > 1e-12}


def commuting_key(comb: Combination) -> tuple:
    """Canonical commuting form modulo relabelling, sign and a monomial (time shift)."""
    best = None
    variants = [comb.rotated(n) for n in range(3)]
    variants += [v.reflected() for v in variants]
    for v in variants:
        polys = commuting_polynomials(v)
        if not polys:
            return ()
        mins = [min(e[k] for p in polys.values() for e in p) for k in range(6)]
        terms = sorted((m, tuple(x - y for x, y in zip(e, mins)), c) for m, p in polys.items() for e, c in p.items())
        for sign in (1.0, -1.0):
            t = tuple((m, e, sign * c) for m, e, c in terms)
            if best is None or t < best:
                best = t
    return best


def _inverse_chain(chain: Sequence[str]) -> tuple[str, ...]:
    return tuple(inverse_operator(op) for op in reversed(chain))


def exact_shift_match(a: Combination, b: Combination) -> tuple[int, tuple[str, ...]] | None:
    r"""(sign, Π) with :math:`a = \pm \Pi\, b` exactly (non-commuting, reduced chains), or None."""
    a = a.simplified()
    b = b.simplified()
    if sorted(a.measurements) != sorted(b.measurements) or a.n_terms() != b.n_terms():
        return None
    m0 = a.measurements[0]
    ch_a, c_a = next(iter(a.polynomial(m0).items()))
    for ch_b, c_b in b.polynomial(m0).items():
        if abs(abs(c_a) - abs(c_b)) > 1e-12:
            continue
        sign = 1 if c_a * c_b > 0 else -1
        pre = simplify_chain(tuple(ch_a) + _inverse_chain(ch_b))
        if b.left_multiplied(pre).scaled(sign).simplified() == a:
            return sign, pre
    return None
