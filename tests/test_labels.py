"""Labels and the paper <-> LISA mapping (``docs/conventions.md``), re-derived from the paper's eq:X."""

import itertools

import pytest
import sympy as sp

from tqpipe import labels

P = {sc: sp.Symbol(f"p{sc}") for sc in labels.SPACECRAFT}
Z = {link: sp.Symbol(f"D{link}") for link in labels.LINKS}  # commuting delays: multiplication


def eta(mosa_lisa: str):
    """η_ij = p_i − D_ij p_j after the RFI reduction (three lasers, commuting delays)."""
    i, j = labels.receiver(mosa_lisa), labels.emitter(mosa_lisa)
    return P[i] - Z[mosa_lisa] * P[j]


def paper_x(mosa_map: dict, delay_map: dict):
    """The paper's X (eq:X, C_1^16) with its symbols replaced through the given tables."""
    D = {k: Z[v] for k, v in delay_map.items()}
    e = {k: eta(v) for k, v in mosa_map.items()}
    Dj, Djp, Dk, Dkp = D["j"], D["j'"], D["k"], D["k'"]
    return sp.expand(
        (1 - Djp * Dj - Djp * Dj * Dk * Dkp + Dk * Dkp * Djp * Dj * Djp * Dj) * e["i"]
        - (1 - Dk * Dkp - Dk * Dkp * Djp * Dj + Djp * Dj * Dk * Dkp * Dk * Dkp) * e["i'"]
        + (Dk - Djp * Dj * Dk - Djp * Dj * Dk * Dkp * Dk + Dk * Dkp * Djp * Dj * Djp * Dj * Dk) * e["j'"]
        - (Djp - Dk * Dkp * Djp * Dj * Djp + Djp * Dj * Dk * Dkp * Dk * Dkp * Djp - Dk * Dkp * Djp) * e["k"]
    )


def test_paper_x_cancels_laser_noise_with_the_design_table():
    assert paper_x(labels.PAPER_MOSA, labels.PAPER_DELAY) == 0


def test_paper_x_does_not_cancel_with_a_wrong_table():
    # every transposition of two delay labels or of two MOSA labels is a wrong table
    failures = 0
    cases = 0
    for table in ("delay", "mosa"):
        base = dict(labels.PAPER_DELAY if table == "delay" else labels.PAPER_MOSA)
        for a, b in itertools.combinations(sorted(base), 2):
            wrong = dict(base)
            wrong[a], wrong[b] = wrong[b], wrong[a]
            args = (labels.PAPER_MOSA, wrong) if table == "delay" else (wrong, labels.PAPER_DELAY)
            # only entries the X combination uses can break it
            used = {"i", "i'", "j'", "k"} if table == "mosa" else {"j", "j'", "k", "k'"}
            if {a, b} & used:
                cases += 1
                failures += paper_x(*args) != 0
    assert cases > 0 and failures == cases


def test_left_right_and_cyclic_structure():
    assert [labels.left_mosa(s) for s in "123"] == ["12", "23", "31"]
    assert [labels.right_mosa(s) for s in "123"] == ["13", "21", "32"]
    assert labels.adjacent_mosa("12") == "13" and labels.adjacent_mosa("21") == "23"
    assert labels.rotate("12") == "23" and labels.rotate("12", 3) == "12"
    assert labels.reflect("12") == "13" and labels.reflect("23") == "32"
    assert labels.reverse("31") == "13"
    # the paper's MOSA table maps i->left of 1, i'->right of 1, and so on cyclically
    for n, (unprimed, primed) in enumerate([("i", "i'"), ("j", "j'"), ("k", "k'")]):
        sc = labels.SPACECRAFT[n]
        assert labels.PAPER_MOSA[unprimed] == labels.left_mosa(sc)
        assert labels.PAPER_MOSA[primed] == labels.right_mosa(sc)


@pytest.mark.parametrize("bad", ["14", "1", "ab"])
def test_unknown_labels_are_rejected(bad):
    with pytest.raises(ValueError, match=repr(bad)):
        labels.check_link(bad)
