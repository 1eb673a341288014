"""Short catalogue names of search-found combinations (class letter, link count, sequence letter).

A path string (``121 -13 32 -21 13 -321 131 -12 23 -31 12 -231``) is exact but unreadable as
a file name, legend or config key, so each reported class gets a short name; the path string
stays in the catalogue entry (``paths``) and in the products' attributes.

Scheme: ``{class}{links}{letter}``, e.g. ``S16a``.

* class -- ``S`` null that vanishes when all six delays are equal (``equal_arm: zero``, like
  C28^16, a second-generation-like residual), ``Z`` null proportional to ζ1 in that limit
  (``equal_arm: zeta``), ``N`` any other null, ``M`` Michelson-like, ``O`` other,
  ``D`` degenerate;
* links -- the number of links;
* letter -- ``a``, ``b``, ... (then ``aa``, ``ab``, ...) in the search's output order (kind,
  laser residual, path string), counted per class and link count.

A class matched to a known catalogue definition is named ``{known}_search`` instead (e.g.
``C28_16_search``; a further class matched to the same definition appends a letter).  Rotation families append ``_r1``..``_r3``.
"""

from __future__ import annotations

import logging
import string
from collections import defaultdict
from collections.abc import Iterable
from typing import Protocol

logger = logging.getLogger(__name__)

#: class letter of (kind, equal_arm); a null's letter depends on its equal-arm limit
_NULL_CLASS = {"zero": "S", "zeta": "Z"}
_KIND_CLASS = {"null": "N", "michelson": "M", "other": "O", "degenerate": "D"}


class _Named(Protocol):
    kind: str
    equal_arm: str
    links: int
    known_as: str | None


def class_letter(kind: str, equal_arm: str) -> str:
    """``S``/``Z``/``N`` for nulls (by their equal-arm limit), ``M``/``O``/``D`` otherwise."""
    if kind not in _KIND_CLASS:
        raise ValueError(f"unknown combination kind {kind!r}; expected one of {sorted(_KIND_CLASS)}")
    if kind == "null":
        return _NULL_CLASS.get(equal_arm, "N")
    return _KIND_CLASS[kind]


def sequence_letters(index: int) -> str:
    """0 -> ``a``, 25 -> ``z``, 26 -> ``aa``, 27 -> ``ab`` (bijective base 26)."""
    if index < 0:
        raise ValueError(f"sequence index must be >= 0, got {index}")
    out = ""
    n = index + 1
    while n:
        n, r = divmod(n - 1, 26)
        out = string.ascii_lowercase[r] + out
    return out


def assign_names(found: Iterable[_Named]) -> list[str]:
    """Names of the classes in ``found`` (in that order), by the module's scheme."""
    counters: dict[tuple[str, int], int] = defaultdict(int)
    names: list[str] = []
    for f in found:
        if f.known_as:
            # a second class matched to the same definition (commuting match) gets a letter
            n = counters[(f.known_as, f.links)]
            names.append(f"{f.known_as}_search" + (sequence_letters(n) if n else ""))
            counters[(f.known_as, f.links)] += 1
            continue
        cls = class_letter(f.kind, f.equal_arm)
        k = (cls, f.links)
        names.append(f"{cls}{f.links}{sequence_letters(counters[k])}")
        counters[k] += 1
    if len(set(names)) != len(names):  # guards the scheme, not the input
        raise AssertionError(f"search names are not unique: {names}")
    return names
