r"""Catalogue of TDI combinations, stored as data (``tqpipe/data/tdi_catalogue.yaml``).

Each YAML entry under ``combinations:`` is one of

* ``components``: pytdi-style mapping ``eta_ij -> [[coefficient, [operators...]], ...]``
  (operators ``D_ij`` / ``A_ij`` or the short forms ``ij`` / ``-ij``);
* ``paths``: a virtual-photon-path string (:meth:`Combination.from_string`), with optional
  ``var`` (default ``eta``) and ``half_way_shift`` (default true);
* ``paper``: polynomials in the paper's notation, ``{i: "1 - D_{j'}D_{j} ...", i': ...}``
  (:func:`from_paper`), with optional ``sign`` (default ``-1``: the paper's η is the
  negative of ours, so the stored polynomial is negated to give the same channel value);
* ``rotate: NAME`` with ``n`` (cyclic 1→2→3 relabelling ``n`` times) or
  ``reflect: NAME`` — derived from another entry;

plus optional ``scale``, ``description``, ``reference``.  A user adds a combination by
adding an entry to a YAML file and passing it to :func:`load_catalogue` (``extra=``); the
pipeline reads the catalogues named by the config key ``tdi.catalogue_extra`` (see
``docs/assumptions.md``, section TDI): a file path, or the name of a catalogue shipped beside
the default one (:data:`PACKAGED_CATALOGUES`, e.g. ``tdi_search_16``).
Unknown measurements or links raise ``ValueError`` naming the entry.
"""

from __future__ import annotations

import logging
import os
import re
from collections.abc import Iterable, Mapping
from functools import lru_cache
from importlib import resources
from typing import Any

from .. import labels
from ..config import parse_yaml
from .combination import Combination, measurement_link

logger = logging.getLogger(__name__)

#: measurement prefixes a catalogue combination may use
ALLOWED_PREFIXES: tuple[str, ...] = ("eta_", "xi_", "isi_", "tmi_", "rfi_")

_PAPER_OP = re.compile(r"\\(?:bf|mathbf|boldsymbol)\{([DA])\}_\{?([ijk]'?)\}?|([DA])_\{?([ijk]'?)\}?")

#: catalogues shipped in ``tqpipe/data`` beside the default one, by the name a config gives them
#: (``tdi.catalogue_extra``). They are data of the package, like the default catalogue: part of
#: the source hash (an edit reruns the workflow) and installed with it.
PACKAGED_CATALOGUES: dict[str, str] = {
    # the 16-link path-string channels: tqpipe tdi search --links 16 --rotations (docs/search.md)
    "tdi_search_16": "data/tdi_search_16.yaml",
}

def default_catalogue_path() -> str:
    """Path of the catalogue shipped with tqpipe."""
    return str(resources.files("tqpipe").joinpath("data/tdi_catalogue.yaml"))

def catalogue_file(catalogue: str | os.PathLike) -> str:
    """File of a catalogue as ``extra=`` or ``tdi.catalogue_extra`` names it: the packaged file of
    a name in :data:`PACKAGED_CATALOGUES` (the name wins over a file of that name), else the
    path itself (relative to the working directory)."""
    name = str(catalogue)
    if name in PACKAGED_CATALOGUES:
        return str(resources.files("tqpipe").joinpath(PACKAGED_CATALOGUES[name]))
    return name

def paper_operator(kind: str, paper_label: str) -> str:
    r"""LISA operator for the paper's :math:`D_x` / :math:`A_x` (mapping in ``labels.PAPER_DELAY``, ``docs/conventions.md``).

    :math:`A_x` is the inverse of :math:`D_x = D_{ij}`, i.e. pytdi's ``A_ji``.
    """
    if paper_label not in labels.PAPER_DELAY:
        raise ValueError(f"unknown paper delay label {paper_label!r}; expected one of {list(labels.PAPER_DELAY)}")
    link = labels.PAPER_DELAY[paper_label]
    return f"D_{link}" if kind == "D" else f"A_{link[::-1]}"

def _parse_paper_polynomial(text: str, where: str) -> dict[tuple[str, ...], float]:
    s = text.replace(" ", "").replace("~", "")
    # strip one pair of enclosing parentheses with optional leading sign: -( ... )
    outer = 1.0
    m = re.fullmatch(r"([+-]?)\((.*)\)", s)
    if m:
        outer = -1.0 if m.group(1) == "-" else 1.0
        s = m.group(2)
    if not s:
        raise ValueError(f"{where}: empty polynomial")
    if s[0] not in "+-":
        s = "+" + s
    out: dict[tuple[str, ...], float] = {}
    for sign, body in re.findall(r"([+-])([^+-]+)", s):
        coef = outer * (1.0 if sign == "+" else -1.0)
        mnum = re.match(r"^(\d+(?:\.\d*)?)", body)
        if mnum:
            coef *= float(mnum.group(1))
            body = body[mnum.end():]
        ops = []
        pos = 0
        for tok in _PAPER_OP.finditer(body):
            if body[pos:tok.start()].strip("*"):
                raise ValueError(f"{where}: cannot parse {body[pos:tok.start()]!r} in term {sign}{body!r}")
            kind = tok.group(1) or tok.group(3)
            lab = tok.group(2) or tok.group(4)
            ops.append(paper_operator(kind, lab))
            pos = tok.end()
        if body[pos:].strip("*"):
            raise ValueError(f"{where}: cannot parse {body[pos:]!r} in term {sign}{body!r}")
        key = tuple(ops)
        out[key] = out.get(key, 0.0) + coef
    return out

def from_paper(polynomials: Mapping[str, str], sign: float = -1.0, name: str | None = None) -> Combination:
    r"""Combination from the paper's notation, mapped to LISA labels.

    ``polynomials`` maps a paper MOSA label (``i``, ``i'``, ``j``, …) to its polynomial,
    e.g. ``{"i": "1 - D_{j'}D_{j}", "i'": "-(1 - D_{k}D_{k'})"}``; LaTeX forms such as
    ``\bf{D}_{i'}`` are accepted.  The paper's :math:`\eta` is the negative of ours, so
    ``sign=-1`` (default) gives the same channel value as the paper.
    """
    comps: dict[str, dict[tuple[str, ...], float]] = {}
    for plab, text in polynomials.items():
        if plab not in labels.PAPER_MOSA:
            raise ValueError(f"unknown paper MOSA label {plab!r}; expected one of {list(labels.PAPER_MOSA)}")
        poly = _parse_paper_polynomial(str(text), f"paper polynomial of eta_{plab}")
        comps[f"eta_{labels.PAPER_MOSA[plab]}"] = {c: sign * v for c, v in poly.items()}
    return Combination(comps, name=name)

def _validate(comb: Combination, entry: str) -> None:
    for m in comb.measurements:
        if not m.startswith(ALLOWED_PREFIXES) or measurement_link(m) is None \
                or m[m.rindex("_") + 1:] not in labels.LINKS:
            raise ValueError(f"catalogue entry {entry!r} names unknown measurement {m!r}; expected one of "
                             f"{', '.join(p + 'ij' for p in ALLOWED_PREFIXES)} with ij in {labels.LINKS}")
    if comb.n_terms() == 0:
        raise ValueError(f"catalogue entry {entry!r} is empty")

def _build(name: str, spec: Any, raw: Mapping[str, Any], done: dict[str, Combination], stack: tuple[str, ...]) -> Combination:
    if name in done:
        return done[name]
    if name in stack:
        raise ValueError(f"catalogue entry {name!r}: circular reference {' -> '.join(stack + (name,))}")
    if not isinstance(spec, Mapping):
        raise ValueError(f"catalogue entry {name!r} must be a mapping, got {type(spec).__name__}")
    kinds = [k for k in ("components", "paths", "paper", "rotate", "reflect") if k in spec]
    if len(kinds) != 1:
        raise ValueError(f"catalogue entry {name!r} needs exactly one of components/paths/paper/rotate/reflect, "
                         f"got {kinds or 'none'}")
    kind = kinds[0]
    try:
        if kind == "components":
            comb = Combination(spec["components"])
        elif kind == "paths":
            comb = Combination.from_string(str(spec["paths"]), var=str(spec.get("var", "eta")),
                                           half_way_shift=bool(spec.get("half_way_shift", True)))
        elif kind == "paper":
            comb = from_paper(spec["paper"], sign=float(spec.get("sign", -1.0)))
        else:
            ref = spec[kind]
            if ref not in raw:
                raise ValueError(f"refers to unknown entry {ref!r}")
            base = _build(ref, raw[ref], raw, done, stack + (name,))
            comb = base.rotated(int(spec.get("n", 1))) if kind == "rotate" else base.reflected()
        if "scale" in spec:
            comb = comb.scaled(float(spec["scale"]))
    except ValueError as exc:
        if str(exc).startswith(f"catalogue entry {name!r}"):
            raise
        raise ValueError(f"catalogue entry {name!r}: {exc}") from None
    _validate(comb, name)
    comb = comb.with_name(name)
    done[name] = comb
    return comb

def parse_catalogue(data: Mapping[str, Any], source: str = "<catalogue>") -> dict[str, Combination]:
    """Build every entry of a parsed catalogue document (``{"combinations": {...}}``)."""
    if not isinstance(data, Mapping) or not isinstance(data.get("combinations"), Mapping):
        raise ValueError(f"{source}: a TDI catalogue needs a top-level 'combinations' mapping")
    raw = data["combinations"]
    done: dict[str, Combination] = {}
    for name in raw:
        if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_.\-]+", name):
            raise ValueError(f"{source}: invalid combination name {name!r}")
        _build(name, raw[name], raw, done, ())
    return {name: done[name] for name in raw}

@lru_cache(maxsize=8)
def _load_file(path: str, mtime: float) -> dict[str, Combination]:
    with open(path, encoding="utf-8") as fh:
        data = parse_yaml(fh)
    return parse_catalogue(data, source=path)

def load_catalogue(path: str | os.PathLike | None = None,
                   extra: Iterable[str | os.PathLike] = ()) -> dict[str, Combination]:
    """Catalogue name -> :class:`Combination` (default file, then ``extra`` catalogues merged).

    ``path`` and each ``extra`` entry are file paths or names of packaged catalogues
    (:func:`catalogue_file`). Later files may add entries or override earlier ones (same
    name).  An entry in an extra file may refer (rotate/reflect) to entries of the base catalogue.
    """
    base = catalogue_file(path) if path is not None else default_catalogue_path()
    files = [base] + [catalogue_file(p) for p in extra]
    merged_raw: dict[str, Any] = {}
    for f in files:
        with open(f, encoding="utf-8") as fh:
            data = parse_yaml(fh)
        if not isinstance(data, Mapping) or not isinstance(data.get("combinations"), Mapping):
            raise ValueError(f"{f}: a TDI catalogue needs a top-level 'combinations' mapping")
        merged_raw.update(data["combinations"])
    if len(files) == 1:
        return dict(_load_file(files[0], os.path.getmtime(files[0])))
    return parse_catalogue({"combinations": merged_raw}, source=" + ".join(files))

def catalogue_metadata(path: str | os.PathLike | None = None) -> dict[str, dict[str, Any]]:
    """Descriptions, references and, for search-found entries, path strings and link counts
    of the entries (for file attributes, legends and docs); ``path`` as in :func:`catalogue_file`."""
    p = catalogue_file(path) if path is not None else default_catalogue_path()
    with open(p, encoding="utf-8") as fh:
        raw = parse_yaml(fh)["combinations"]
    return {k: {kk: v[kk] for kk in ("description", "reference", "paths", "links") if kk in v} for k, v in raw.items()}

#: channels the pipeline writes by default (``docs/stages.md``)
DEFAULT_CHANNELS: tuple[str, ...] = (
    "X", "Y", "Z",
    "C3_12_r1", "C3_12_r2", "C3_12_r3",
    "C3_14_r1", "C3_14_r2", "C3_14_r3",
    "C28_16_r1", "C28_16_r2", "C28_16_r3",
)

def get(name: str, catalogue: Mapping[str, Combination] | None = None) -> Combination:
    """One catalogue entry; ``ValueError`` listing the known names if absent."""
    cat = load_catalogue() if catalogue is None else catalogue
    if name not in cat:
        raise ValueError(f"unknown TDI combination {name!r}; catalogue has {sorted(cat)}")
    return cat[name]
