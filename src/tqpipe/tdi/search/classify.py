r"""Classification of combinations in the symmetric-arm and equal-arm limits.

Symmetric arms (:math:`d_{ij}=d_{ji}`, :math:`D_1, D_2, D_3` distinct, commuting, the limit
in which C3^12, C3^14 and C28^16 are defined): ``null`` if every η polynomial is :math:`f(D_1,D_2,D_3)` times the
first-generation fully symmetric Sagnac ζ1's, with one nonzero :math:`f`; ``michelson`` if the
combination is :math:`f` times a first-generation Michelson X1, Y1 or Z1; ``other`` otherwise
(Sagnac-like, mixed); ``degenerate`` if it vanishes for symmetric arms.  :func:`equal_arm_kind`
takes all six delays equal instead.
"""

from __future__ import annotations

import logging
from collections import defaultdict
from collections.abc import Mapping

from ... import labels
from ..combination import Combination
from .algebra import Laurent, commuting_polynomials

logger = logging.getLogger(__name__)

#: the first-generation Michelson X1 (reference spacecraft 1), a classification reference
#: and the laser-residual reference
X1_PATH = "13121 -13121"

_ARM = {"23": 0, "32": 0, "31": 1, "13": 1, "12": 2, "21": 2}  # D1, D2, D3 (arm opposite sc 1, 2, 3)


def symmetric_polynomials(comb: Combination) -> dict[str, Laurent]:
    """η polynomials for symmetric, commuting arms: exponents of (D1, D2, D3)."""
    out: dict[str, Laurent] = {}
    for m, poly in commuting_polynomials(comb).items():
        acc: Laurent = {}
        for e, c in poly.items():
            k = [0, 0, 0]
            for link, x in zip(labels.LINKS, e):
                k[_ARM[link]] += x
            acc[tuple(k)] = acc.get(tuple(k), 0.0) + c
        acc = {k: v for k, v in acc.items() if v != 0.0}
        if acc:
            out[m[-2:]] = acc
    return out


def _lmul(p: Laurent, q: Laurent) -> Laurent:
    out: Laurent = defaultdict(float)
    for e1, c1 in p.items():
        for e2, c2 in q.items():
            out[tuple(x + y for x, y in zip(e1, e2))] += c1 * c2
    return {k: v for k, v in out.items() if abs(v) > 1e-12}


def _proportional(v: Mapping[str, Laurent], w: Mapping[str, Laurent]) -> bool:
    """v = f w for one nonzero rational f: all cross products v_i w_j == v_j w_i, same support."""
    if set(v) != set(w) or not v:
        return False
    keys = sorted(v)
    for a in keys:
        for b in keys:
            if a < b:
                l, r = _lmul(v[a], w[b]), _lmul(v[b], w[a])
                if set(l) != set(r) or any(abs(l[k] - r[k]) > 1e-9 for k in l):
                    return False
    return True


def _zeta1() -> Combination:
    return Combination({"eta_12": [(1, ["D_23"])], "eta_23": [(1, ["D_31"])], "eta_31": [(1, ["D_12"])],
                        "eta_13": [(-1, ["D_32"])], "eta_32": [(-1, ["D_21"])], "eta_21": [(-1, ["D_13"])]})


_REF_SYM = None


def _references() -> dict[str, dict[str, Laurent]]:
    global _REF_SYM
    if _REF_SYM is None:
        x1 = Combination.from_string(X1_PATH)
        _REF_SYM = {"zeta1": symmetric_polynomials(_zeta1())}
        for n in range(3):
            _REF_SYM[f"michelson_r{n + 1}"] = symmetric_polynomials(x1.rotated(n))
    return _REF_SYM


def classify(comb: Combination) -> str:
    """``null`` | ``michelson`` | ``other`` | ``degenerate`` (symmetric-arm limit, module doc)."""
    v = symmetric_polynomials(comb)
    if not v:
        return "degenerate"
    ref = _references()
    if _proportional(v, ref["zeta1"]):
        return "null"
    if any(_proportional(v, ref[f"michelson_r{n}"]) for n in (1, 2, 3)):
        return "michelson"
    return "other"


def _collapse(p: Mapping[str, Laurent]) -> dict[str, Laurent]:
    """(D1, D2, D3) polynomials -> one variable D (all six delays equal)."""
    out: dict[str, Laurent] = {}
    for m, q in p.items():
        acc: Laurent = defaultdict(float)
        for e, c in q.items():
            acc[(sum(e),)] += c
        acc = {k: v for k, v in acc.items() if abs(v) > 1e-12}
        if acc:
            out[m] = acc
    return out


def equal_arm_kind(comb: Combination) -> str:
    """All six delays equal (one D, commuting): ``zeta`` (f(D) ζ1, f ≠ 0), ``zero`` (vanishes),
    ``michelson`` (f(D) X1/Y1/Z1) or ``other``.  Coarser than :func:`classify`: e.g. C28^16 is
    ``zero`` here and ``null`` there."""
    v = _collapse(symmetric_polynomials(comb))
    if not v:
        return "zero"
    ref = _references()
    if _proportional(v, _collapse(ref["zeta1"])):
        return "zeta"
    if any(_proportional(v, _collapse(ref[f"michelson_r{n}"])) for n in (1, 2, 3)):
        return "michelson"
    return "other"


def symmetric_factor(comb: Combination, kind: str) -> str | None:
    """The factor f (sympy string, D1..D3) of a null / Michelson-like combination."""
    if kind not in ("null", "michelson"):
        return None
    import sympy as sp

    D = sp.symbols("D1 D2 D3", positive=True)
    v = symmetric_polynomials(comb)
    ref = _references()
    cands = ["zeta1"] if kind == "null" else [f"michelson_r{n}" for n in (1, 2, 3)]
    for name in cands:
        w = ref[name]
        if not _proportional(v, w):
            continue
        m = sorted(v)[0]
        ev = lambda p: sum(c * sp.Mul(*[d ** e for d, e in zip(D, k)]) for k, c in p.items())  # noqa: E731
        f = sp.factor(sp.cancel(ev(v[m]) / ev(w[m])))
        return str(f) + ("" if kind == "null" else f" x {name.replace('michelson_', 'X1_')}")
    return None
