"""Spacecraft, MOSA and link labels — the one place that knows them.

Conventions (LISA / pytdi, ``lisaconstants.indexing``):

* spacecraft ``"1"``, ``"2"``, ``"3"``;
* MOSA ``"ij"`` sits on spacecraft *i* and points to spacecraft *j*;
* link / delay ``"ij"`` is *received* at *i* and *emitted* by *j*, so the light
  travel time ``d_ij`` belongs to the measurement of MOSA ``ij``;
* order used everywhere: ``12, 23, 31, 13, 32, 21`` (the three left MOSAs, then
  the three right ones).

For a cyclic triple (i, j, k) = (1, 2, 3), (2, 3, 1), (3, 1, 2) the left MOSA of
spacecraft i is ``ij`` and the right one ``ik``.

The paper (Fig. ``fig:constellationDemo``) labels MOSAs i, i', j, j', k, k' and
delays D_i … D_k'.  With i=1, j=2, k=3 the mapping (tabulated in ``docs/conventions.md``, re-derived in
``tests/test_labels.py`` from the paper's ``eq:X``) is :data:`PAPER_MOSA` and
:data:`PAPER_DELAY`.
"""

from __future__ import annotations

SPACECRAFT: tuple[str, ...] = ("1", "2", "3")
MOSAS: tuple[str, ...] = ("12", "23", "31", "13", "32", "21")
LINKS: tuple[str, ...] = MOSAS
LEFT_MOSAS: tuple[str, ...] = ("12", "23", "31")
RIGHT_MOSAS: tuple[str, ...] = ("13", "21", "32")

#: paper MOSA name -> LISA MOSA label
PAPER_MOSA: dict[str, str] = {
    "i": "12", "i'": "13",
    "j": "23", "j'": "21",
    "k": "31", "k'": "32",
}
#: paper delay subscript (D_x) -> LISA delay label
PAPER_DELAY: dict[str, str] = {
    "i": "23", "i'": "32",
    "j": "31", "j'": "13",
    "k": "12", "k'": "21",
}

_CYCLE = {"1": "2", "2": "3", "3": "1"}
_REFLECT = {"1": "1", "2": "3", "3": "2"}


def check_sc(sc: str) -> str:
    """Return ``sc`` if it is a spacecraft label, else raise ``ValueError``."""
    if sc not in SPACECRAFT:
        raise ValueError(f"unknown spacecraft label {sc!r}; expected one of {SPACECRAFT}")
    return sc


def check_link(link: str) -> str:
    """Return ``link`` if it is a MOSA/link label, else raise ``ValueError``."""
    if link not in MOSAS:
        raise ValueError(f"unknown link/MOSA label {link!r}; expected one of {MOSAS}")
    return link


def receiver(link: str) -> str:
    """Spacecraft that receives on ``link`` (and carries MOSA ``link``)."""
    return check_link(link)[0]


def emitter(link: str) -> str:
    """Spacecraft that emits the beam received on ``link``."""
    return check_link(link)[1]


def reverse(link: str) -> str:
    """The opposite link ``ji`` of ``ij`` (also: the distant MOSA facing MOSA ``ij``)."""
    check_link(link)
    return link[::-1]


def cyclic_triple(sc: str) -> tuple[str, str, str]:
    """(i, j, k) with i = ``sc`` and j, k the next spacecraft in cyclic order."""
    i = check_sc(sc)
    j = _CYCLE[i]
    return i, j, _CYCLE[j]


def left_mosa(sc: str) -> str:
    """Left MOSA ``ij`` of spacecraft i (paper: MOSA i)."""
    i, j, _ = cyclic_triple(sc)
    return i + j


def right_mosa(sc: str) -> str:
    """Right MOSA ``ik`` of spacecraft i (paper: MOSA i')."""
    i, _, k = cyclic_triple(sc)
    return i + k


def is_left(mosa: str) -> bool:
    """True for the left MOSAs ``12, 23, 31``."""
    return check_link(mosa) in LEFT_MOSAS


def adjacent_mosa(mosa: str) -> str:
    """The other MOSA on the same spacecraft (``12`` <-> ``13``)."""
    i = receiver(mosa)
    return right_mosa(i) if is_left(mosa) else left_mosa(i)


def mosas_of(sc: str) -> tuple[str, str]:
    """(left, right) MOSAs of spacecraft ``sc``."""
    return left_mosa(sc), right_mosa(sc)


def rotate(label: str, n: int = 1) -> str:
    """Cyclic relabelling 1→2→3→1 applied ``n`` times to every digit of ``label``."""
    for ch in label:
        check_sc(ch)
    out = label
    for _ in range(n % 3):
        out = "".join(_CYCLE[c] for c in out)
    return out


def reflect(label: str) -> str:
    """Reflection that fixes spacecraft 1 and swaps 2 <-> 3 (left <-> right MOSAs)."""
    for ch in label:
        check_sc(ch)
    return "".join(_REFLECT[c] for c in label)
