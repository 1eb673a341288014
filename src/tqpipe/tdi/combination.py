r"""TDI combinations as data: measurement -> polynomial of time-shift operator chains.

A combination is

.. math::  X = \sum_m P_m\, y_m, \qquad P_m = \sum_n c_{mn}\, \Pi_{mn},

with :math:`y_m` a measurement (``"eta_12"``, ``"isi_23"``, …), :math:`c_{mn}` real
coefficients and :math:`\Pi_{mn} = O_1 O_2 \cdots O_k` an operator *chain* applied
leftmost-outermost, :math:`O_1(O_2(\cdots O_k\, y))`.  Operators (LISA / pytdi labels,
``docs/conventions.md``):

* ``D_ij`` (also written ``"ij"``): delay, :math:`D_{ij} x(t) = x(t - d_{ij}(t))`;
* ``A_ij`` (also written ``"-ij"``): advancement, the exact inverse of :math:`D_{ji}`,
  :math:`A_{ij} x(t) = x(t + a_{ij}(t))` with :math:`a_{ij}(t) = d_{ji}(t + a_{ij}(t))`.

Since :math:`A_{ji}` is the exact inverse of :math:`D_{ij}`, adjacent pairs
``D_ij A_ji`` and ``A_ji D_ij`` are identities and are removed by :meth:`simplified`.

The class is a pure algebraic object (no numerics): see :mod:`tqpipe.tdi.delays` for
evaluation.  Construction from pytdi-style component dicts, from virtual-photon-path
strings (:meth:`Combination.from_string`) and from YAML (:mod:`tqpipe.tdi.catalogue`).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from numbers import Real
from typing import Any

from .. import labels

Chain = tuple[str, ...]
Polynomial = dict[Chain, float]

_OP_RE = re.compile(r"^([AD])_?(\d\d)$")
_SHORT_RE = re.compile(r"^(-?)(\d\d)$")
_MEAS_RE = re.compile(r"^(?P<prefix>.*?)(?P<link>\d\d)$")


def parse_operator(token: Any) -> str:
    """Canonical form ``"D_ij"`` / ``"A_ij"`` of an operator token.

    Accepts ``"D_12"``, ``"D12"``, ``"A_12"``, ``"12"`` (delay) and ``"-12"`` (advancement,
    pytdi 1.x notation).  Raises ``ValueError`` naming the token otherwise.
    """
    if isinstance(token, int):
        token = str(token)
    if not isinstance(token, str):
        raise ValueError(f"operator {token!r} is not a string")
    tok = token.strip()
    m = _OP_RE.match(tok)
    if m:
        kind, link = m.group(1), m.group(2)
    else:
        m = _SHORT_RE.match(tok)
        if not m:
            raise ValueError(f"cannot parse time-shift operator {token!r}; expected D_ij, A_ij, 'ij' or '-ij'")
        kind, link = ("A" if m.group(1) else "D"), m.group(2)
    if link not in labels.LINKS:
        raise ValueError(f"operator {token!r} names unknown link {link!r}; links are {labels.LINKS}")
    return f"{kind}_{link}"


def split_operator(op: str) -> tuple[str, str]:
    """(``"D"`` or ``"A"``, link) of a canonical operator."""
    return op[0], op[2:]


def inverse_operator(op: str) -> str:
    """Exact inverse: ``D_ij`` <-> ``A_ji``."""
    kind, link = split_operator(op)
    return f"{'A' if kind == 'D' else 'D'}_{link[::-1]}"


def parse_chain(ops: Iterable[Any]) -> Chain:
    """Tuple of canonical operators."""
    if isinstance(ops, str):
        raise ValueError(f"operator chain must be a list of operators, got the string {ops!r}")
    return tuple(parse_operator(o) for o in ops)


def simplify_chain(chain: Chain) -> Chain:
    """Remove adjacent exact-inverse pairs (``D_ij A_ji``, ``A_ji D_ij``) repeatedly."""
    out: list[str] = []
    for op in chain:
        if out and out[-1] == inverse_operator(op):
            out.pop()
        else:
            out.append(op)
    return tuple(out)


def measurement_link(name: str) -> str | None:
    """Trailing link label ``ij`` of a measurement name such as ``eta_12`` (or None)."""
    m = _MEAS_RE.match(name)
    if m and m.group("link") in labels.LINKS:
        return m.group("link")
    return None


def _map_measurement(name: str, fn) -> str:
    m = _MEAS_RE.match(name)
    if not m or m.group("link") not in labels.LINKS:
        raise ValueError(f"cannot relabel measurement {name!r}: it does not end in a link label")
    return m.group("prefix") + fn(m.group("link"))


def _map_op(op: str, fn) -> str:
    kind, link = split_operator(op)
    return f"{kind}_{fn(link)}"


def chain_path(chain: Chain, end: str) -> tuple[str, ...] | None:
    r"""Spacecraft node path :math:`s_0 \to s_1 \to \dots \to s_m = \text{end}` of a chain.

    Operator :math:`O_l` with indices (x, y) links :math:`s_{l-1}=x` to :math:`s_l=y`
    (``docs/clock.md``).  Returns ``None`` if the chain is not connected, i.e. some :math:`O_l` does
    not end where :math:`O_{l+1}` starts.
    """
    nodes = [end]
    cur = end
    for op in reversed(chain):
        _, link = split_operator(op)
        if link[1] != cur:
            return None
        cur = link[0]
        nodes.append(cur)
    return tuple(reversed(nodes))


class Combination:
    """A TDI combination: mapping measurement name -> polynomial of operator chains.

    ``components`` is either pytdi style, ``{"eta_12": [(1.0, ["D_13", "D_31"]), ...]}``,
    or already ``{"eta_12": {("D_13", "D_31"): 1.0}}``.  Coefficients of identical chains
    add; zero terms are dropped.  Instances are immutable by convention (operations return
    new objects).
    """

    __slots__ = ("_terms", "name")

    def __init__(self, components: Mapping[str, Any] | None = None, name: str | None = None):
        self.name = name
        terms: dict[str, Polynomial] = {}
        for meas, poly in (components or {}).items():
            if not isinstance(meas, str) or not meas:
                raise ValueError(f"measurement key {meas!r} must be a non-empty string")
            items = poly.items() if isinstance(poly, Mapping) else _pairs(meas, poly)
            acc = terms.setdefault(meas, {})
            for chain, coef in items:
                chain = parse_chain(chain)
                acc[chain] = acc.get(chain, 0.0) + float(coef)
        self._terms = {m: {c: v for c, v in p.items() if v != 0.0} for m, p in terms.items()}
        self._terms = {m: p for m, p in self._terms.items() if p}

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_string(cls, paths: str, var: str = "eta", half_way_shift: bool = True,
                    name: str | None = None) -> "Combination":
        r"""Combination from virtual photon paths (Vallisneri 2005; pytdi string form).

        ``paths`` is a space-separated list of beams, e.g. ``"13121 -13121"`` (X1).
        A beam ``s_0 s_1 … s_m`` *without* sign is followed forward in time: the photon
        leaves :math:`s_0`, each hop :math:`s \to s'` is read by :math:`\eta_{s's}` at
        :math:`s'` and brought back to the start event by advancements, contributing
        :math:`+T\,A_{ss'}\,\eta_{s's}` where :math:`T` is the product of the advancements
        of the earlier hops; then :math:`T \leftarrow T A_{ss'}`.  A beam with a leading
        ``-`` is followed backward in time: hop :math:`s \to s'` contributes
        :math:`-T\,\eta_{ss'}` and :math:`T \leftarrow T D_{ss'}`.  :math:`T` runs through
        all beams in order (the beams form one closed virtual interferometer).  With
        ``half_way_shift`` the result is left-multiplied by the inverse of the first half
        of the accumulated operators, which moves the reference event to the middle of the
        path (for X2 this turns every advancement into delays).
        """
        total: list[str] = []
        comb = cls({})
        if not paths.strip():
            return cls({}, name=name)
        for beam in paths.split():
            backward = beam.startswith("-")
            nodes = beam[1:] if backward else beam
            if len(nodes) < 2 or any(ch not in labels.SPACECRAFT for ch in nodes):
                raise ValueError(f"virtual photon path {beam!r} must list at least two spacecraft 1/2/3")
            for s, s2 in zip(nodes[:-1], nodes[1:]):
                if s == s2:
                    raise ValueError(f"virtual photon path {beam!r} repeats spacecraft {s}")
                if backward:
                    comb = comb - cls({f"{var}_{s}{s2}": {tuple(total): 1.0}})
                    total.append(f"D_{s}{s2}")
                else:
                    comb = comb + cls({f"{var}_{s2}{s}": {tuple(total) + (f"A_{s}{s2}",): 1.0}})
                    total.append(f"A_{s}{s2}")
        if half_way_shift:
            prefix = tuple(inverse_operator(op) for op in reversed(total[: len(total) // 2]))
            comb = comb.left_multiplied(prefix)
        comb = comb.simplified()
        comb.name = name
        return comb

    # ------------------------------------------------------------------ inspection
    @property
    def measurements(self) -> tuple[str, ...]:
        """Measurement names, in insertion order."""
        return tuple(self._terms)

    def polynomial(self, measurement: str) -> Polynomial:
        """Copy of the polynomial :math:`P_m` of ``measurement`` (empty if absent)."""
        return dict(self._terms.get(measurement, {}))

    def items(self):
        """(measurement, polynomial) pairs (copies)."""
        return [(m, dict(p)) for m, p in self._terms.items()]

    @property
    def chains(self) -> set[Chain]:
        """Every distinct operator chain."""
        return {c for p in self._terms.values() for c in p}

    @property
    def operators(self) -> set[str]:
        """Every distinct atomic operator."""
        return {op for c in self.chains for op in c}

    @property
    def links(self) -> set[str]:
        """Links whose delays the combination needs (A_ij needs d_ji)."""
        out = set()
        for op in self.operators:
            kind, link = split_operator(op)
            out.add(link if kind == "D" else link[::-1])
        return out

    def n_terms(self) -> int:
        """Total number of (measurement, chain) terms."""
        return sum(len(p) for p in self._terms.values())

    def max_chain_length(self) -> int:
        """Longest chain (number of operators)."""
        return max((len(c) for c in self.chains), default=0)

    def to_components(self) -> dict[str, list[tuple[float, list[str]]]]:
        """pytdi-style component dict (``{"eta_12": [(c, ["D_13", ...]), ...]}``)."""
        return {m: [(c, list(ch)) for ch, c in p.items()] for m, p in self._terms.items()}

    def to_yaml_components(self) -> dict[str, list[list]]:
        """Component dict with plain lists, as stored in the YAML catalogue."""
        return {m: [[_num(c), list(ch)] for ch, c in p.items()] for m, p in self._terms.items()}

    # ------------------------------------------------------------------ algebra
    def __add__(self, other: "Combination") -> "Combination":
        if not isinstance(other, Combination):
            return NotImplemented
        out = {m: dict(p) for m, p in self._terms.items()}
        for m, p in other._terms.items():
            acc = out.setdefault(m, {})
            for c, v in p.items():
                acc[c] = acc.get(c, 0.0) + v
        return Combination(out)

    def __neg__(self) -> "Combination":
        return self.scaled(-1.0)

    def __sub__(self, other: "Combination") -> "Combination":
        if not isinstance(other, Combination):
            return NotImplemented
        return self + (-other)

    def scaled(self, factor: float) -> "Combination":
        """Multiply every coefficient by ``factor``."""
        if not isinstance(factor, Real):
            raise ValueError(f"scale factor must be a real number, got {factor!r}")
        return Combination({m: {c: v * float(factor) for c, v in p.items()} for m, p in self._terms.items()})

    def __mul__(self, factor: float) -> "Combination":
        if isinstance(factor, Real):
            return self.scaled(factor)
        return NotImplemented

    __rmul__ = __mul__

    def left_multiplied(self, chain: Sequence[str]) -> "Combination":
        r""":math:`\Pi\,X`: apply the operator chain ``chain`` after the combination."""
        pre = parse_chain(chain)
        return Combination({m: {pre + c: v for c, v in p.items()} for m, p in self._terms.items()})

    def right_multiplied(self, measurement: str, chain: Sequence[str]) -> Polynomial:
        r""":math:`P_m\,\Pi`: the polynomial of ``measurement`` with ``chain`` appended
        innermost (e.g. a TX angle of MOSA ji meets :math:`P_{ij} D_{ij}`)."""
        post = parse_chain(chain)
        return {c + post: v for c, v in self._terms.get(measurement, {}).items()}

    def compose(self, mapping: Mapping[str, "Combination"]) -> "Combination":
        r"""Substitute measurements by combinations: :math:`y_m \to \sum_k Q_{mk} z_k`.

        Result :math:`\sum_m P_m \sum_k Q_{mk} z_k` (chains concatenated, P's chain
        outermost).  Measurements absent from ``mapping`` are kept as they are.
        """
        out = Combination({})
        for m, p in self._terms.items():
            if m in mapping:
                inner = mapping[m]
                for c, v in p.items():
                    out = out + inner.left_multiplied(c).scaled(v)
            else:
                out = out + Combination({m: p})
        return out

    __matmul__ = compose

    def simplified(self) -> "Combination":
        """Cancel exact-inverse operator pairs and merge identical chains."""
        out: dict[str, Polynomial] = {}
        for m, p in self._terms.items():
            acc = out.setdefault(m, {})
            for c, v in p.items():
                s = simplify_chain(c)
                acc[s] = acc.get(s, 0.0) + v
        return Combination(out, name=self.name)

    def rotated(self, n: int = 1) -> "Combination":
        """Cyclic relabelling 1→2→3→1 (``n`` times) of operators and measurements."""
        fn = lambda link: labels.rotate(link, n)  # noqa: E731
        return self._relabel(fn)

    def reflected(self) -> "Combination":
        """Relabelling that fixes spacecraft 1 and swaps 2 <-> 3."""
        return self._relabel(labels.reflect)

    def _relabel(self, fn) -> "Combination":
        out: dict[str, Polynomial] = {}
        for m, p in self._terms.items():
            m2 = _map_measurement(m, fn)
            acc = out.setdefault(m2, {})
            for c, v in p.items():
                c2 = tuple(_map_op(op, fn) for op in c)
                acc[c2] = acc.get(c2, 0.0) + v
        return Combination(out)

    def renamed(self, mapping: Mapping[str, str]) -> "Combination":
        """Rename measurement keys (e.g. ``eta_12`` -> ``w_12``)."""
        out: dict[str, Polynomial] = {}
        for m, p in self._terms.items():
            acc = out.setdefault(mapping.get(m, m), {})
            for c, v in p.items():
                acc[c] = acc.get(c, 0.0) + v
        return Combination(out)

    def with_name(self, name: str | None) -> "Combination":
        """Same combination with a new name."""
        c = Combination(self._terms)
        c.name = name
        return c

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Combination):
            return NotImplemented
        return self.simplified()._terms == other.simplified()._terms

    def __hash__(self) -> int:  # pragma: no cover - mutable-looking, keep unhashable semantics explicit
        raise TypeError("Combination is not hashable")

    def __repr__(self) -> str:
        return f"Combination(name={self.name!r}, measurements={list(self._terms)}, terms={self.n_terms()})"

    def __str__(self) -> str:
        parts = []
        for m, p in self._terms.items():
            mon = " ".join(f"{'+' if v >= 0 else '-'}{_num(abs(v))}[{','.join(c)}]" for c, v in p.items())
            parts.append(f"{m}: {mon}")
        return (self.name or "Combination") + " { " + "; ".join(parts) + " }"


def _pairs(meas: str, poly: Any) -> list[tuple[Chain, float]]:
    if not isinstance(poly, (list, tuple)):
        raise ValueError(f"polynomial of {meas!r} must be a list of (coefficient, [operators]) pairs, got {poly!r}")
    out = []
    for k, mono in enumerate(poly):
        if not isinstance(mono, (list, tuple)) or len(mono) != 2:
            raise ValueError(f"term {k} of {meas!r} must be a (coefficient, [operators]) pair, got {mono!r}")
        coef, ops = mono
        if isinstance(coef, bool) or not isinstance(coef, Real):
            raise ValueError(f"term {k} of {meas!r}: coefficient {coef!r} is not a real number")
        out.append((parse_chain(ops), float(coef)))
    return out


def _num(v: float) -> float | int:
    return int(v) if float(v).is_integer() else float(v)
