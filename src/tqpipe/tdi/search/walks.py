r"""Signed walks over virtual photon paths: hops, path strings, symmetries and enumeration.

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
"""

from __future__ import annotations

import logging
import math
from collections import defaultdict
from collections.abc import Mapping, Sequence

import numpy as np

from ... import labels
from ..combination import Combination

logger = logging.getLogger(__name__)

Hop = tuple[str, str, int]
Walk = tuple[Hop, ...]

SC = labels.SPACECRAFT
#: every hop (from, to, sign) in a fixed order; the hop code is its index
HOPS: tuple[Hop, ...] = tuple((a, b, s) for a in SC for b in SC if a != b for s in (1, -1))
_HOP_CODE = {h: k for k, h in enumerate(HOPS)}
LINK_INDEX = {l: k for k, l in enumerate(labels.LINKS)}

#: the 6 spacecraft relabellings as maps on "1","2","3" (rotations r^0..r^2, then reflected)
RELABELS: tuple[dict[str, str], ...] = tuple(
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
        out[LINK_INDEX[l]] += w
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
                k = LINK_INDEX[l]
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
        for m in RELABELS:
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
