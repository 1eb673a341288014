"""Write search results as a catalogue YAML file (``load_catalogue(extra=[path])``)."""

from __future__ import annotations

import logging
import os
import tempfile
from collections.abc import Iterable
from typing import Any

import yaml

from ... import labels
from .find import KNOWN, Found, SearchResult
from .walks import SC, path_string, relabel_walk

logger = logging.getLogger(__name__)


def _sci(x: float | None) -> float | None:
    return None if x is None else float(f"{x:.4g}")


def write_catalogue(results: SearchResult | Iterable[SearchResult] | Iterable[Found], path, *,
                    kinds: Iterable[str] | None = ("null",), max_residual: float | None = None,
                    rotations: bool = False) -> list[str]:
    """Write found combinations to a catalogue YAML file (``load_catalogue(extra=[path])``).

    One entry per class, under its short name (:mod:`.names`), stored as
    ``paths:`` (virtual photon paths, ``half_way_shift: true``) with the measured laser
    residual relative to X1 (``laser_residual_vs_X1``), the exact-shift cross-check
    (``shift_residual_vs_X1``), ``links``, ``kind``, ``known_as``/``match`` when matched
    to a known definition, and the symmetric-arm factor of null channels.  ``kinds``
    filters (None: all; ``equal_arm:zeta`` etc. select by :func:`equal_arm_kind`); ``max_residual`` drops classes above that residual; with
    ``rotations`` the family ``{name}_r1``, ``_r2``, ``_r3`` is written too (the class rotated by
    0, 1, 2 spacecraft, with ``rotation_of``), so that the name is an estimation channel like
    ``C3_14``.  Returns the entry names.  Writes atomically.
    """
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
                             "reference": "virtual photon path search (Muratore et al. 2020), tqpipe tdi search",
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
                                                 "description": f"rotation {n} of {f.name} = {f.paths} (reference spacecraft {n + 1})",
                                                 "laser_residual_vs_X1": _sci(f.residual)}
    doc = {"combinations": entries}
    header = ("# TDI combinations found by tqpipe.tdi.search (virtual photon paths).\n"
              "# Load with tqpipe.tdi.load_catalogue(extra=[this file]).  Names {class}{links}{letter}:\n"
              "# S null vanishing for equal arms (like C28_16), Z null prop. to zeta1 for equal arms,\n"
              "# N other null, M Michelson-like, O other, D degenerate; letters in search order;\n"
              "# {known}_search: a known definition; _r1.._r3: rotations; paths: the path string.\n"
              "# laser_residual_vs_X1: rms of the first-order laser residual (engine, linear-phase\n"
              "# lasers) relative to X1 (13121 -13121); shift_residual_vs_X1: the same from the exact\n"
              "# total time shift; both on the analytic reference delays (tqpipe.tdi.search.residuals).\n")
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
