r"""The combination search: enumerate, check, reduce, classify, measure and name all classes of a length.

Walk classes (:mod:`.walks`) are checked for laser freedom, grouped by their commuting form
(:mod:`.algebra`), classified (:mod:`.classify`), measured (:mod:`.residuals`); one
representative per group (smallest laser residual, ties by path string) is reported, matched
to the known catalogue definitions and named (:mod:`.names`).
"""

from __future__ import annotations

import logging
import time
from collections import defaultdict
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from ..combination import Combination
from .algebra import commuting_key, commuting_laser_content, exact_shift_match
from .classify import classify, equal_arm_kind, symmetric_factor
from .names import assign_names
from .residuals import ResidualMeter, ResidualSetup
from .walks import (RELABELS, Walk, is_laser_free_commuting, path_string, relabel_walk, reverse_walk, rotate_walk, walk_classes, walk_combination)

logger = logging.getLogger(__name__)

#: known definitions the search can match (catalogue entry of the reference rotation)
KNOWN: dict[str, str] = {"X": "X", "C3_12": "C3_12_r1", "C3_14": "C3_14_r1", "C28_16": "C28_16_r1"}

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

    #: catalogue name (:func:`~tqpipe.tdi.search.names.assign_names`), set by :func:`search`
    name: str = ""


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
    from ..catalogue import load_catalogue

    cat = load_catalogue()
    return {k: (cat[e], commuting_key(cat[e])) for k, e in KNOWN.items()}


def _match_known(rep: Walk, comb: Combination, known: Mapping[str, tuple[Combination, tuple]],
                 key: tuple) -> tuple[str | None, str | None]:
    for name, (ref, rkey) in known.items():
        if rkey != key:
            continue
        # exact (non-commuting) match to any relabelling/reversal/rotation of the walk
        L = len(rep)
        for m in RELABELS:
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
        found.append(Found(walk=w, paths=paths, links=links, kind=kind, combination=c,
                           commuting_key=key, n_walk_classes=len(members), known_as=name, match=match,
                           residual=r if meter else None, shift_residual=s,
                           factor=symmetric_factor(c, kind) if kind in ("null",) else None, equal_arm=eq))
        if progress and len(found) % 100 == 0:
            logger.info("%d links: %d classes done (%.0f s)", links, len(found), time.perf_counter() - t0)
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
    for f, name in zip(found, assign_names(found)):
        f.name = name
        f.combination = f.combination.with_name(name)
    return SearchResult(links=links, found=found, counts=counts, seconds=time.perf_counter() - t0,
                        setup=setup if measure else None)
