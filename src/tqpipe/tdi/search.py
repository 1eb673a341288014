r"""Search for laser-free TDI combinations over virtual photon paths (issue 8).

A *signed walk* is a closed sequence of hops :math:`s \to s'` between spacecraft, each
followed forward (``+1``) or backward (``-1``) in time.  Written as a virtual-photon-path
string (runs of equal sign, backward runs with a leading ``-``) it is exactly what
:meth:`~tqpipe.tdi.combination.Combination.from_string` builds: a forward hop
:math:`s \to s'` contributes :math:`+T A_{ss'} \eta_{s's}`, a backward hop
:math:`-T \eta_{ss'}`, with :math:`T` the product of the earlier hop operators
(:math:`A_{ss'}` resp. :math:`D_{ss'}`).  Cutting the closed walk at two points gives the
usual picture of Muratore et al. (2020): the *difference of two virtual photon paths*
(each a sequence of delays and advancements) with the same start and end events.  The
*length* of a combination is the number of hops (links).

Laser noise
-----------
With :math:`\eta_{ij} = D_{ij} p_j - p_i` every hop term telescopes *exactly*, also for
non-commuting, time-varying delays, because :math:`A_{ss'}` is the exact inverse of
:math:`D_{s's}`: forward :math:`T A_{ss'}(D_{s's}p_s - p_{s'}) = T p_s - (T A_{ss'}) p_{s'}`,
backward :math:`-T(D_{ss'}p_{s'} - p_s) = T p_s - (T D_{ss'}) p_{s'}`.  A closed walk from
spacecraft :math:`s_0` therefore has the laser content

.. math::  (1 - T_{\rm tot})\, p_{s_0},

with :math:`T_{\rm tot}` the chain of all hop operators.  For commuting delays
:math:`T_{\rm tot}` is the monomial :math:`\prod_l D_l^{\,n_l^- - n_l^+}`, where a forward hop
:math:`s\to s'` traverses link :math:`s's` "+" and a backward hop :math:`s\to s'` traverses
link :math:`ss'` "−".  The exact criterion is therefore: **every one of the six links is
traversed as often forward as backward** (then the walk is automatically closed: the hops pair
into opposite moves).  Equivalently, the two photon paths have the same multiset of links and
the same start and end; they need *not* be loops returning to the start spacecraft.  The
criterion is checked against the engine's symbolic test in ``tests/test_tdi_search.py``.
With time-varying delays the residual is :math:`p(t) - p(t - \Delta(t))`,
:math:`\Delta` the total shift of :math:`T_{\rm tot}` (``DelayModel.nested_shift``).

Walks with an immediate retrace (a hop followed by the reverse hop with the opposite sign:
the two terms cancel exactly) are excluded, cyclically too; the remaining walks are reduced
words and are enumerated by meet-in-the-middle on the link balance.

Symmetry reduction
------------------
* spacecraft relabelling (3 rotations x reflection): exact;
* walk reversal (hops reversed, signs flipped): exactly :math:`-T_{\rm tot}^{-1}` times the
  combination (sign and time shift);
* cyclic shift of the start hop: a left multiplication by the inverse of the moved hop's
  operator (a time shift), exact up to the moved terms picking up :math:`T_{\rm tot}`
  (i.e. up to the laser-residual commutator; the first-order residual is invariant).

Walk classes are then grouped by their *commuting form* (six Laurent polynomials in the six
delays, modulo relabelling, sign and a monomial = overall time shift); one representative per
group (smallest measured laser residual) is reported.

Classification (symmetric arms, :math:`d_{ij}=d_{ji}`, :math:`D_1, D_2, D_3` distinct,
commuting, as DESIGN §4.4): ``null`` if every η polynomial is :math:`f(D_1,D_2,D_3)` times the
first-generation fully symmetric Sagnac ζ1's, with one nonzero :math:`f`; ``michelson`` if the
combination is :math:`f` times a first-generation Michelson X1, Y1 or Z1; ``other`` otherwise
(Sagnac-like, mixed); ``degenerate`` if it vanishes for symmetric arms.

Public API: :func:`search`, :func:`enumerate_walks`, :func:`write_catalogue`, :func:`main`,
:func:`path_string`, :func:`parse_path`, :func:`walk_combination`, :func:`classify`,
:func:`commuting_laser_content`, :func:`measure_residuals`, :class:`SearchResult`.
"""

from __future__ import annotations

import argparse
import math
import time
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import labels
from .combination import Combination, inverse_operator, simplify_chain, split_operator

Hop = tuple[str, str, int]
Walk = tuple[Hop, ...]
Laurent = dict[tuple[int, ...], float]

SC = labels.SPACECRAFT
#: every hop (from, to, sign) in a fixed order; the hop code is its index
HOPS: tuple[Hop, ...] = tuple((a, b, s) for a in SC for b in SC if a != b for s in (1, -1))
_HOP_CODE = {h: k for k, h in enumerate(HOPS)}
_LINK_INDEX = {l: k for k, l in enumerate(labels.LINKS)}

#: the first-generation Michelson X1 (reference spacecraft 1), the residual reference
X1_PATH = "13121 -13121"

#: known definitions the search can match (catalogue entry of the reference rotation)
KNOWN: dict[str, str] = {"X": "X", "C3_12": "C3_12_r1", "C3_14": "C3_14_r1", "C28_16": "C28_16_r1"}

#: the 6 spacecraft relabellings as maps on "1","2","3" (rotations r^0..r^2, then reflected)
_RELABELS: tuple[dict[str, str], ...] = tuple(
    {s: (labels.reflect(labels.rotate(s, n)) if refl else labels.rotate(s, n)) for s in SC}
    for refl in (False, True) for n in range(3))


# ----------------------------------------------------------------------------- walks

def hop_operator(hop: Hop) -> str:
    """Operator a hop multiplies into T: ``A_ss'`` (forward) or ``D_ss'`` (backward)."""
    a, b, s = hop
    return f"A_{a}{b}" if s > 0 else f"D_{a}{b}"


def hop_link(hop: Hop) -> tuple[str, int]:
    """(link, ±1): forward hop s->s' traverses link s's (+1), backward hop link ss' (−1)."""
    a, b, s = hop
    return (f"{b}{a}", +1) if s > 0 else (f"{a}{b}", -1)


def is_retrace(h1: Hop, h2: Hop) -> bool:
    """h2 undoes h1 (same link, opposite sign): their two terms cancel exactly."""
    return h1[0] == h2[1] and h1[1] == h2[0] and h1[2] != h2[2]


def link_balance(walk: Sequence[Hop]) -> tuple[int, ...]:
    """Net traversals (forward − backward) of each link, in ``labels.LINKS`` order."""
    out = [0] * 6
    for h in walk:
        l, w = hop_link(h)
        out[_LINK_INDEX[l]] += w
    return tuple(out)


def is_closed(walk: Sequence[Hop]) -> bool:
    """Each hop starts where the previous ended, and the last ends at the first's start."""
    return all(walk[k][1] == walk[(k + 1) % len(walk)][0] for k in range(len(walk)))


def is_laser_free_commuting(walk: Sequence[Hop]) -> bool:
    r"""Exact criterion: closed and :math:`T_{\rm tot} = 1` for commuting delays (balance 0)."""
    return len(walk) > 0 and is_closed(walk) and not any(link_balance(walk))


def total_chain(walk: Sequence[Hop]) -> tuple[str, ...]:
    r""":math:`T_{\rm tot}` as an operator chain (leftmost outermost)."""
    return tuple(hop_operator(h) for h in walk)


def path_string(walk: Sequence[Hop]) -> str:
    """Virtual-photon-path string of a walk (runs of equal sign; backward runs start with -)."""
    beams: list[str] = []
    cur_sign = None
    cur = ""
    for a, b, s in walk:
        if s != cur_sign:
            if cur:
                beams.append(("" if cur_sign > 0 else "-") + cur)
            cur_sign, cur = s, a
        cur += b
    if cur:
        beams.append(("" if cur_sign > 0 else "-") + cur)
    return " ".join(beams)


def parse_path(paths: str) -> Walk:
    """Inverse of :func:`path_string` (beams must join: each starts where the last ended)."""
    hops: list[Hop] = []
    for beam in paths.split():
        s = -1 if beam.startswith("-") else 1
        nodes = beam.lstrip("-")
        if len(nodes) < 2 or any(c not in SC for c in nodes):
            raise ValueError(f"virtual photon path {beam!r} must list at least two spacecraft 1/2/3")
        if hops and hops[-1][1] != nodes[0]:
            raise ValueError(f"beam {beam!r} does not start where the previous one ended ({hops[-1][1]})")
        for a, b in zip(nodes[:-1], nodes[1:]):
            if a == b:
                raise ValueError(f"virtual photon path {beam!r} repeats spacecraft {a}")
            hops.append((a, b, s))
    return tuple(hops)


def path_label(paths: str) -> str:
    """Catalogue name of a path string: ``vp_`` + path with spaces as underscores."""
    return "vp_" + paths.replace(" ", "_")


def walk_combination(walk: Sequence[Hop], half_way_shift: bool = True, name: str | None = None) -> Combination:
    """The combination of a walk, built by the engine's own :meth:`Combination.from_string`."""
    return Combination.from_string(path_string(walk), half_way_shift=half_way_shift, name=name)


def relabel_walk(walk: Sequence[Hop], mapping: Mapping[str, str]) -> Walk:
    return tuple((mapping[a], mapping[b], s) for a, b, s in walk)


def reverse_walk(walk: Sequence[Hop]) -> Walk:
    """Hops in reverse order, each reversed with the opposite sign (= −T⁻¹ × combination)."""
    return tuple((b, a, -s) for a, b, s in reversed(walk))


def rotate_walk(walk: Sequence[Hop], k: int) -> Walk:
    """Start the closed walk at hop k (a time shift, see module docstring)."""
    k %= len(walk)
    return tuple(walk[k:]) + tuple(walk[:k])


# ----------------------------------------------------------------------------- enumeration

def _half_walks(length: int) -> dict[tuple[str, str], list[tuple[tuple[int, ...], Walk]]]:
    """All retrace-free walks of ``length`` hops: (start, end) -> [(link balance, hops)]."""
    out: dict[tuple[str, str], list] = defaultdict(list)

    def rec(path: list[Hop], node: str, bal: list[int]) -> None:
        if len(path) == length:
            out[(path[0][0], node)].append((tuple(bal), tuple(path)))
            return
        for b in SC:
            if b == node:
                continue
            for s in (1, -1):
                h = (node, b, s)
                if path and is_retrace(path[-1], h):
                    continue
                l, w = hop_link(h)
                k = _LINK_INDEX[l]
                bal[k] += w
                path.append(h)
                rec(path, b, bal)
                path.pop()
                bal[k] -= w

    for s0 in SC:
        rec([], s0, [0] * 6)
    return out


def enumerate_walks(length: int, start: str = "1") -> list[Walk]:
    """Every cyclically reduced, link-balanced closed walk of ``length`` hops from ``start``.

    Meet in the middle: a first half (ceil(L/2) hops) from ``start`` to e and a second half
    from e back to ``start`` with the opposite link balance; no retrace at the two joints.
    Deterministic order.  Every closed balanced walk appears with each of its rotations that
    start at ``start`` (the others are relabellings of those).
    """
    if length < 2 or length % 2:
        raise ValueError(f"a laser-free walk has an even number of links (>= 2), got {length}")
    h1 = (length + 1) // 2
    h2 = length - h1
    first = _half_walks(h1)
    second = first if h2 == h1 else _half_walks(h2)
    index: dict[tuple, list[Walk]] = defaultdict(list)
    for (s, e), lst in second.items():
        if e != start:
            continue
        for bal, hops in lst:
            index[(s, bal)].append(hops)
    out: list[Walk] = []
    for (s, e), lst in sorted(first.items()):
        if s != start:
            continue
        for bal, p in lst:
            for q in index.get((e, tuple(-x for x in bal)), ()):
                if is_retrace(p[-1], q[0]) or is_retrace(q[-1], p[0]):
                    continue
                out.append(p + q)
    return out


def _code_tables() -> tuple[np.ndarray, np.ndarray]:
    """Hop-code maps for the 6 relabellings, without and with reversal: (12, 12)."""
    maps = []
    for rev in (False, True):
        for m in _RELABELS:
            tab = np.empty(len(HOPS), dtype=np.int64)
            for k, (a, b, s) in enumerate(HOPS):
                h = (m[b], m[a], -s) if rev else (m[a], m[b], s)
                tab[k] = _HOP_CODE[h]
            maps.append(tab)
    return np.stack(maps), np.array([False] * 6 + [True] * 6)


def canonical_codes(walks: Sequence[Walk]) -> np.ndarray:
    """Canonical integer key of each walk: min over relabelling x reversal x cyclic shift."""
    if not walks:
        return np.empty(0, dtype=np.int64)
    L = len(walks[0])
    if any(len(w) != L for w in walks):
        raise ValueError("canonical_codes needs walks of one length")
    base = len(HOPS)
    if L * math.log2(base) > 62:
        raise ValueError(f"walks of {L} hops do not fit a 63-bit key")
    codes = np.array([[_HOP_CODE[h] for h in w] for w in walks], dtype=np.int64)
    tabs, revs = _code_tables()
    weights = base ** np.arange(L - 1, -1, -1, dtype=np.int64)
    best = np.full(len(walks), np.iinfo(np.int64).max, dtype=np.int64)
    for tab, rev in zip(tabs, revs):
        c = tab[codes]
        if rev:
            c = c[:, ::-1]
        for k in range(L):
            key = np.roll(c, -k, axis=1) @ weights
            np.minimum(best, key, out=best)
    return best


def decode(key: int, length: int) -> Walk:
    """Walk of a canonical key."""
    base = len(HOPS)
    digits = []
    for _ in range(length):
        key, d = divmod(int(key), base)
        digits.append(d)
    return tuple(HOPS[d] for d in reversed(digits))


def walk_classes(length: int) -> tuple[list[Walk], int]:
    """Canonical representatives (sorted by key) and the number of raw walks from sc 1."""
    raw = enumerate_walks(length)
    keys = np.unique(canonical_codes(raw))
    return [decode(k, length) for k in keys], len(raw)


# ----------------------------------------------------------------------------- algebra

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


# ----------------------------------------------------------------------------- classification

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


# ----------------------------------------------------------------------------- residuals

@dataclass(frozen=True)
class ResidualSetup:
    """Laser-only toy data for the residual measurement (``tqpipe.tdi.toy``)."""

    duration: float = 7200.0
    fs: float = 5.0
    seed: int = 2024
    delay_seed: int = 1
    drift_scale: float = 1.0
    band: tuple[float, float] = (5e-3, 0.5)
    order: int = 31
    #: replace d_ij, d_ji by their arm mean +- the constant initial asymmetry (they drift alike)
    drift_alike: bool = False


class ResidualMeter:
    r"""Laser residual of combinations relative to X1 on one set of laser-only data.

    ``measured``: median over ``band`` of the ASD ratio (combination / X1), both evaluated by
    the engine (:func:`~tqpipe.tdi.evaluate` on carriers) on the same toy data with realistic
    time-varying delays (:func:`~tqpipe.tdi.toy.toy_delays`).  ``shift``: rms of the exact
    total shift :math:`\Delta(t)` of :math:`T_{\rm tot}` relative to X1's (the residual is
    :math:`p(t) - p(t-\Delta)`), a cross-check free of interpolation error.
    """

    def __init__(self, setup: ResidualSetup = ResidualSetup()):
        from . import toy
        from .delays import DelayModel

        self.setup = setup
        n = int(round(setup.duration * setup.fs))
        if n < 9000:
            raise ValueError(f"residual measurement needs at least 9000 samples (duration x fs), got {n}: "
                             "the leakage-safe ASD crops 2 x 3000 edge samples")
        ltt = toy.toy_delays(n, setup.fs, drift_scale=setup.drift_scale, seed=setup.delay_seed)
        if setup.drift_alike:
            for ij in ("12", "23", "31"):
                a, b = labels.LINKS.index(ij), labels.LINKS.index(ij[::-1])
                mean = 0.5 * (ltt[a] + ltt[b])
                half = 0.5 * (ltt[a, 0] - ltt[b, 0])
                ltt[a], ltt[b] = mean + half, mean - half
        rng = np.random.default_rng(np.random.SeedSequence([setup.seed, 8]))
        self.meas, _ = toy.laser_measurements(ltt, setup.fs, rng, split=None)
        self.dm = DelayModel(ltt, setup.fs)
        x1 = parse_path(X1_PATH)
        self._ref_asd = self._asd(walk_combination(x1))
        self._ref_shift = self._shift_rms(x1)

    def _asd(self, comb: Combination) -> np.ndarray:
        from . import toy
        from .evaluate import evaluate
        from .intervar import on_carriers

        v, _ = evaluate(on_carriers(comb), self.meas, self.dm, order=self.setup.order)
        f, a = toy.residual_asd(v, self.setup.fs, fmin=1e-3, fmax=1.0)
        self._f = f
        return a

    def _shift_rms(self, walk: Sequence[Hop]) -> float:
        tau = self.dm.nested_shift(total_chain(walk)) / self.dm.fs
        ok = np.isfinite(tau)
        return float(np.sqrt(np.mean(tau[ok] ** 2)))

    def measured(self, comb: Combination) -> float:
        a = self._asd(comb)
        lo, hi = self.setup.band
        sel = (self._f > lo) & (self._f < hi)
        return float(np.median(a[sel] / self._ref_asd[sel]))

    def shift(self, walk: Sequence[Hop]) -> float:
        return self._shift_rms(walk) / self._ref_shift


def measure_residuals(combinations: Mapping[str, Combination], setup: ResidualSetup = ResidualSetup()
                      ) -> dict[str, float]:
    """Measured laser residual relative to X1 of arbitrary combinations (e.g. catalogue entries)."""
    meter = ResidualMeter(setup)
    return {k: meter.measured(c) for k, c in combinations.items()}


# ----------------------------------------------------------------------------- search

@dataclass
class Found:
    """One reported combination (representative of a class)."""

    walk: Walk
    paths: str
    links: int
    kind: str
    combination: Combination
    commuting_key: tuple = field(repr=False)
    n_walk_classes: int = 1
    known_as: str | None = None
    match: str | None = None          # "exact" (= ±Π·entry) or "commuting"
    residual: float | None = None     # measured, relative to X1
    shift_residual: float | None = None
    factor: str | None = None
    equal_arm: str = "other"          # equal_arm_kind (all six delays equal)

    def selected(self, kinds: Iterable[str] | None) -> bool:
        """Kind filter: ``null``, ``michelson``, ``other``, ``degenerate`` or ``equal_arm:K``."""
        if kinds is None:
            return True
        ks = set(kinds)
        return self.kind in ks or f"equal_arm:{self.equal_arm}" in ks

    @property
    def name(self) -> str:
        return path_label(self.paths)


@dataclass
class SearchResult:
    links: int
    found: list[Found]
    counts: dict[str, int]
    seconds: float
    setup: ResidualSetup | None

    def of_kind(self, kind: str) -> list[Found]:
        return [f for f in self.found if f.kind == kind]

    def known(self) -> dict[str, Found]:
        return {f.known_as: f for f in self.found if f.known_as}


def _known_definitions() -> dict[str, tuple[Combination, tuple]]:
    from .catalogue import load_catalogue

    cat = load_catalogue()
    return {k: (cat[e], commuting_key(cat[e])) for k, e in KNOWN.items()}


def _match_known(rep: Walk, comb: Combination, known: Mapping[str, tuple[Combination, tuple]],
                 key: tuple) -> tuple[str | None, str | None]:
    for name, (ref, rkey) in known.items():
        if rkey != key:
            continue
        # exact (non-commuting) match to any relabelling/reversal/rotation of the walk
        L = len(rep)
        for m in _RELABELS:
            w = relabel_walk(rep, m)
            for ww in (w, reverse_walk(w)):
                for k in range(L):
                    if exact_shift_match(ref, walk_combination(rotate_walk(ww, k))) is not None:
                        return name, "exact"
        return name, "commuting"
    return None, None


def search(links: int, *, measure: bool = True, setup: ResidualSetup = ResidualSetup(),
           kinds: Iterable[str] | None = None, progress: bool = False) -> SearchResult:
    """Enumerate, check, reduce, classify and (optionally) measure all ``links``-link combinations.

    ``kinds`` restricts which classes get the (costly) residual measurement and are kept in
    the result (default: all).  Counts are always for the full search.
    """
    t0 = time.perf_counter()
    reps, n_raw = walk_classes(links)
    counts: dict[str, int] = {"walks_from_sc1": n_raw, "walk_classes": len(reps)}
    known = _known_definitions()
    groups: dict[tuple, list[tuple[Walk, Combination]]] = {}
    n_zero = 0
    for w in reps:
        if not is_laser_free_commuting(w):  # enumeration guarantees it; kept as a guard
            raise AssertionError(f"enumerated walk {path_string(w)!r} is not link-balanced")
        c = walk_combination(w)
        if commuting_laser_content(c):
            raise AssertionError(f"walk {path_string(w)!r} passes the balance but not the laser check")
        key = commuting_key(c)
        if not key:
            n_zero += 1  # vanishes identically for commuting delays (pure commutator)
            continue
        groups.setdefault(key, []).append((w, c))
    counts["vanishing_commuting"] = n_zero
    counts["combinations"] = len(groups)
    wanted = None if kinds is None else list(kinds)
    meter = ResidualMeter(setup) if measure else None
    found: list[Found] = []
    by_kind: dict[str, int] = defaultdict(int)
    for key in sorted(groups):
        members = groups[key]
        kind = classify(members[0][1])
        eq = equal_arm_kind(members[0][1])
        by_kind[kind] += 1
        by_kind[f"equal_arm:{eq}"] += 1
        probe = Found(walk=members[0][0], paths="", links=links, kind=kind, combination=members[0][1],
                      commuting_key=key, equal_arm=eq)
        if not probe.selected(wanted):
            continue
        best = None
        for w, c in members:
            r = meter.measured(c) if meter else None
            s = meter.shift(w) if meter else None
            cand = (r if r is not None else 0.0, path_string(w), w, c, s)
            if best is None or cand[:2] < best[:2]:
                best = cand
        r, paths, w, c, s = best
        name, match = _match_known(w, c, known, key)
        found.append(Found(walk=w, paths=paths, links=links, kind=kind, combination=c.with_name(path_label(paths)),
                           commuting_key=key, n_walk_classes=len(members), known_as=name, match=match,
                           residual=r if meter else None, shift_residual=s,
                           factor=symmetric_factor(c, kind) if kind in ("null",) else None, equal_arm=eq))
        if progress and len(found) % 100 == 0:
            print(f"  {links} links: {len(found)} classes done ({time.perf_counter() - t0:.0f} s)", flush=True)
    for k in ("null", "michelson", "other", "degenerate"):
        counts[k] = by_kind.get(k, 0)
    for k in ("zeta", "zero", "michelson", "other"):
        counts[f"equal_arm:{k}"] = by_kind.get(f"equal_arm:{k}", 0)
    if meter:
        res = [f.residual for f in found]
        counts["measured"] = len(res)
        counts["residual_below_1e-3"] = sum(r < 1e-3 for r in res)
        counts["residual_below_1e-1"] = sum(r < 1e-1 for r in res)
    found.sort(key=lambda f: ({"null": 0, "michelson": 1, "other": 2, "degenerate": 3}[f.kind],
                              f.residual if f.residual is not None else 0.0, f.paths))
    return SearchResult(links=links, found=found, counts=counts, seconds=time.perf_counter() - t0,
                        setup=setup if measure else None)


# ----------------------------------------------------------------------------- catalogue file

def _sci(x: float | None) -> float | None:
    return None if x is None else float(f"{x:.4g}")


def write_catalogue(results: SearchResult | Iterable[SearchResult] | Iterable[Found], path, *,
                    kinds: Iterable[str] | None = ("null",), max_residual: float | None = None,
                    rotations: bool = False) -> list[str]:
    """Write found combinations to a catalogue YAML file (``load_catalogue(extra=[path])``).

    One entry per class, named by its path string (:func:`path_label`), stored as
    ``paths:`` (virtual photon paths, ``half_way_shift: true``) with the measured laser
    residual relative to X1 (``laser_residual_vs_X1``), the exact-shift cross-check
    (``shift_residual_vs_X1``), ``links``, ``kind``, ``known_as``/``match`` when matched
    to a known definition, and the symmetric-arm factor of null channels.  ``kinds``
    filters (None: all; ``equal_arm:zeta`` etc. select by :func:`equal_arm_kind`); ``max_residual`` drops classes above that residual; with
    ``rotations`` the family ``{name}_r1``, ``_r2``, ``_r3`` is written too (the class rotated by
    0, 1, 2 spacecraft, with ``rotation_of``), so that the name is an estimation channel like
    ``C3_14``.  Returns the entry names.  Writes atomically.
    """
    import os
    import tempfile

    import yaml

    if isinstance(results, SearchResult):
        items = list(results.found)
    else:
        items = []
        for r in results:
            items.extend(r.found if isinstance(r, SearchResult) else [r])
    entries: dict[str, dict[str, Any]] = {}
    for f in items:
        if not f.selected(kinds):
            continue
        if max_residual is not None and (f.residual is None or f.residual > max_residual):
            continue
        desc = f"{f.links}-link {f.kind} combination from tqpipe.tdi.search"
        if f.known_as:
            desc += f"; equals {f.known_as} ({KNOWN[f.known_as]}) up to symmetry, sign and time shift ({f.match})"
        e: dict[str, Any] = {"paths": f.paths, "half_way_shift": True, "description": desc,
                             "reference": "virtual photon path search (Muratore et al. 2020), tqpipe issue 8",
                             "links": f.links, "kind": f.kind, "equal_arm": f.equal_arm,
                             "laser_residual_vs_X1": _sci(f.residual),
                             "shift_residual_vs_X1": _sci(f.shift_residual),
                             "walk_classes": f.n_walk_classes}
        if f.known_as:
            e["known_as"] = f.known_as
            e["match"] = f.match
        if f.factor:
            e["symmetric_arm_factor"] = f.factor
        entries[f.name] = e
        if rotations:  # the channel family {name}_r1..r3, as C3_14_r1..r3 in the base catalogue
            for n in (0, 1, 2):
                w = relabel_walk(f.walk, {s: labels.rotate(s, n) for s in SC})
                entries[f"{f.name}_r{n + 1}"] = {"paths": path_string(w), "half_way_shift": True, "links": f.links,
                                                 "kind": f.kind, "rotation_of": f.name, "n": n,
                                                 "description": f"rotation {n} of {f.name} (reference spacecraft {n + 1})",
                                                 "laser_residual_vs_X1": _sci(f.residual)}
    doc = {"combinations": entries}
    header = ("# TDI combinations found by tqpipe.tdi.search (virtual photon paths).\n"
              "# Load with tqpipe.tdi.load_catalogue(extra=[this file]).  laser_residual_vs_X1: median\n"
              "# ASD ratio to first-generation X1 (13121 -13121) on laser-only toy data (5e-3-0.5 Hz).\n")
    d = os.path.dirname(os.path.abspath(str(path)))
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=d, suffix=".yaml.tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(header)
            yaml.safe_dump(doc, fh, sort_keys=False, width=200)
        os.replace(tmp, str(path))
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return list(entries)


# ----------------------------------------------------------------------------- command line

def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    """Arguments of ``tqpipe tdi search`` (pass a sub-parser to wire it into the CLI)."""
    p = parser or argparse.ArgumentParser(prog="tqpipe tdi search",
                                          description="Search virtual-photon-path TDI combinations (issue 8).")
    p.add_argument("--links", type=int, nargs="+", default=[16], choices=[12, 14, 16],
                   help="combination length(s) in links (default 16)")
    p.add_argument("--out", required=True, help="catalogue YAML file to write")
    p.add_argument("--kinds", default="null",
                   help="comma-separated kinds to measure and write: null,michelson,other,degenerate, "
                        "equal_arm:zeta|zero|michelson|other, or 'all' (default null)")
    p.add_argument("--max-residual", type=float, default=None,
                   help="write only classes with laser residual relative to X1 below this")
    p.add_argument("--rotations", action="store_true",
                   help="also write each class's rotations NAME_r1..r3 (an estimation channel family)")
    p.add_argument("--duration", type=float, default=ResidualSetup.duration,
                   help="toy laser data length for the residual [s] (default 7200)")
    p.add_argument("--seed", type=int, default=ResidualSetup.seed, help="seed of the toy lasers")
    p.add_argument("--quiet", action="store_true")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """``tqpipe tdi search --links 16 --out FILE``; prints a summary, returns 0."""
    args = build_parser().parse_args(argv)
    kinds = None if args.kinds.strip() == "all" else [k.strip() for k in args.kinds.split(",") if k.strip()]
    ok = {"null", "michelson", "other", "degenerate"} | {f"equal_arm:{k}" for k in ("zeta", "zero", "michelson", "other")}
    bad = [k for k in (kinds or []) if k not in ok]
    if bad:
        raise SystemExit(f"--kinds: unknown kind(s) {bad}")
    setup = ResidualSetup(duration=args.duration, seed=args.seed)
    results = []
    for L in args.links:
        r = search(L, setup=setup, kinds=kinds, progress=not args.quiet)
        results.append(r)
        if not args.quiet:
            print(format_summary(r))
    names = write_catalogue(results, args.out, kinds=kinds, max_residual=args.max_residual,
                            rotations=args.rotations)
    if not args.quiet:
        print(f"wrote {len(names)} entries to {args.out}")
    return 0


def format_summary(r: SearchResult) -> str:
    c = r.counts
    lines = [f"{r.links} links: {c['walks_from_sc1']} walks from sc 1, {c['walk_classes']} walk classes, "
             f"{c['combinations']} combinations (modulo symmetry, sign, time shift; {c['vanishing_commuting']} "
             f"vanish for commuting delays): null {c['null']}, michelson {c['michelson']}, other {c['other']}, "
             f"degenerate {c['degenerate']} (all six delays equal: zeta {c['equal_arm:zeta']}, zero "
             f"{c['equal_arm:zero']}); {r.seconds:.1f} s"
             + (f"; measured {c['measured']}: residual/X1 < 1e-3: {c['residual_below_1e-3']}, "
                f"< 1e-1: {c['residual_below_1e-1']}" if "measured" in c else "")]
    for f in r.found:
        if f.known_as or f.kind == "null" or f.equal_arm in ("zeta", "zero"):
            res = "n/a" if f.residual is None else f"{f.residual:.3g}"
            sh = "n/a" if f.shift_residual is None else f"{f.shift_residual:.3g}"
            lines.append(f"  {f.kind:9s} {f.equal_arm:9s} {f.paths:44s} residual/X1 {res:>9s} (shift {sh:>9s})"
                         + (f"  = {f.known_as} [{f.match}]" if f.known_as else "")
                         + (f"  f={f.factor}" if f.factor else ""))
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
