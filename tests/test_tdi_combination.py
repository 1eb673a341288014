"""Combination algebra, parsing, catalogue content and bad-input errors (no numerics)."""

from __future__ import annotations

import textwrap

import pytest

from tqpipe.tdi import Combination, DEFAULT_CHANNELS, from_paper, load_catalogue
from tqpipe.tdi.catalogue import parse_catalogue
from tqpipe.tdi.combination import chain_path, parse_operator, simplify_chain

# The paper's equations, transcribed from the paper's LaTeX source (\bf{D}_{x} -> D_{x}).
# C3^14: the stray "A" in "D_{i}A A_{j'}" (eta_k term) is read as D_{i}A_{j'} (docs/conventions.md, "The TDI catalogue").
PAPER_X = {
    "i": r"(1 - \bf{D}_{j'}\bf{D}_{j} - \bf{D}_{j'}\bf{D}_{j}\bf{D}_{k}\bf{D}_{k'} + \bf{D}_{k}\bf{D}_{k'}\bf{D}_{j'}\bf{D}_{j}\bf{D}_{j'}\bf{D}_{j})",
    "i'": r"-(1 - \bf{D}_{k}\bf{D}_{k'} - \bf{D}_{k}\bf{D}_{k'}\bf{D}_{j'}\bf{D}_{j} + \bf{D}_{j'}\bf{D}_{j}\bf{D}_{k}\bf{D}_{k'}\bf{D}_{k}\bf{D}_{k'})",
    "j'": r"(\bf{D}_{k} - \bf{D}_{j'}\bf{D}_{j}\bf{D}_{k} - \bf{D}_{j'}\bf{D}_{j}\bf{D}_{k}\bf{D}_{k'}\bf{D}_{k} + \bf{D}_{k}\bf{D}_{k'}\bf{D}_{j'}\bf{D}_{j}\bf{D}_{j'}\bf{D}_{j}\bf{D}_{k})",
    "k": r"-(\bf{D}_{j'} - \bf{D}_{k}\bf{D}_{k'}\bf{D}_{j'}\bf{D}_{j}\bf{D}_{j'} + \bf{D}_{j'}\bf{D}_{j}\bf{D}_{k}\bf{D}_{k'}\bf{D}_{k}\bf{D}_{k'}\bf{D}_{j'} - \bf{D}_{k}\bf{D}_{k'}\bf{D}_{j'})",
}
PAPER_C312 = {
    "i'": r"(\bf{D}_{i'}\bf{D}_{i}\bf{A}_{j'} - \bf{D}_{j}\bf{A}_{k'}\bf{D}_{i}\bf{A}_{j'})",
    "j'": r"-(\bf{D}_{j}\bf{A}_{k'} - \bf{D}_{j}\bf{A}_{k'}\bf{D}_{i}\bf{A}_{j'}\bf{D}_{k})",
    "i": r"(\bf{D}_{j}\bf{A}_{k'}\bf{D}_{i}\bf{A}_{j'} - \bf{D}_{i'}\bf{D}_{i}\bf{A}_{j'})",
    "j": r"-(\bf{D}_{i'} - \bf{D}_{j}\bf{A}_{k'})",
    "k": r"(1 - \bf{D}_{i'}\bf{D}_{i}\bf{A}_{j'}\bf{D}_{k}\bf{A}_{i'})",
    "k'": r"-(1 - \bf{D}_{i'}\bf{D}_{i}\bf{A}_{j'}\bf{D}_{k}\bf{A}_{i'})",
}
PAPER_C314 = {
    "i": r"(\bf{D}_{i}\bf{A}_{j'}-\bf{D}_{k'}\bf{D}_{k}\bf{D}_{i}\bf{A}_{j'} + \bf{D}_{i}\bf{A}_{j'}\bf{D}_{k}\bf{A}_{i'}\bf{D}_{j} - \bf{D}_{k'})",
    "i'": r"-(\bf{D}_{i}\bf{A}_{j'} - \bf{D}_{k'}\bf{D}_{k}\bf{D}_{i}\bf{A}_{j'})",
    "k'": r"-(\bf{D}_{i}\bf{A}_{j'}\bf{D}_{k}\bf{A}_{i'} - \bf{D}_{k'}\bf{D}_{k}\bf{D}_{i}\bf{A}_{j'}\bf{D}_{k}\bf{A}_{i'})",
    "j'": r"-(1 - \bf{D}_{i}\bf{A}_{j'}\bf{D}_{k}\bf{A}_{i'}\bf{D}_{j}\bf{D}_{k})",
    "k": r"(\bf{D}_{i}\bf{A}_{j'}\bf{D}_{k}\bf{A}_{i'} - \bf{D}_{k'}\bf{D}_{k}\bf{D}_{i}\bf{A}_{j'}\bf{D}_{k}\bf{A}_{i'})",
    "j": r"(1 - \bf{D}_{k'}\bf{D}_{k})",
}
# C28^16 (Hartwig & Muratore 2022), pytdi form ("-ij" = A_ij)
PYTDI_C28 = {
    "eta_12": [(1, ["-12", "23", "-31"]), (-1, ["-13", "-31", "12", "23", "-31"]),
               (1, ["-12", "23", "-31", "12", "-23", "-31"]), (-1, ["-13", "-31"])],
    "eta_32": [(-1, ["-12", "23", "-31", "12", "-23"]), (1, ["-13", "-31", "12", "23", "-31", "12", "-23"])],
    "eta_23": [(1, ["-12"]), (-1, ["-13", "-31", "12"])],
    "eta_13": [(1, ["-13", "-31", "12", "23", "-31"]), (-1, ["-12", "23", "-31"]),
               (-1, ["-12", "23", "-31", "12", "-23", "-31"]), (1, ["-13", "-31"])],
    "eta_31": [(1, ["-13"]), (-1, ["-13", "-31", "12", "23", "-31", "12", "-23"])],
    "eta_21": [(-1, ["-12"]), (1, ["-12", "23", "-31", "12", "-23", "-31", "12"])],
}


@pytest.fixture(scope="module")
def cat():
    return load_catalogue()


def test_catalogue_has_the_design_channels(cat):
    assert set(DEFAULT_CHANNELS) <= set(cat)
    assert [cat[n].n_terms() for n in ("X", "C3_12_r1", "C3_14_r1", "C28_16_r1")] == [16, 12, 14, 16]
    for base in ("C3_12", "C3_14", "C28_16"):
        r1, r2, r3 = (cat[f"{base}_r{k}"] for k in (1, 2, 3))
        assert r2 == r1.rotated(1) and r3 == r1.rotated(2) and r1 == r3.rotated(1)
        assert r1 != r2
    assert cat["Y"] == cat["X"].rotated() and cat["Z"] == cat["X"].rotated(2)


def test_catalogue_matches_the_paper_equations(cat):
    # stored polynomials are the paper's negated (the paper's eta is -ours)
    assert cat["X"] == from_paper(PAPER_X)
    assert cat["C3_12_r1"] == from_paper(PAPER_C312)
    assert cat["C3_14_r1"] == from_paper(PAPER_C314)
    assert cat["C28_16_r1"] == Combination(PYTDI_C28)
    # the paper's own sign gives the negative
    assert cat["X"] == -from_paper(PAPER_X, sign=+1.0)


def test_paper_mapping_of_advancements():
    # paper A_{j'} = inverse of D_{j'} = D_13 -> pytdi A_31
    c = from_paper({"i": "A_{j'}"}, sign=1.0)
    assert c.polynomial("eta_12") == {("A_31",): 1.0}


def test_X_from_virtual_photon_path_equals_catalogue(cat):
    x = Combination.from_string("131212131 -121313121")
    assert x == cat["X"]
    x1 = Combination.from_string("12131 -12131")
    expected = Combination({
        "eta_13": [(1, []), (-1, ["D_12", "D_21"])],
        "eta_31": [(1, ["D_13"]), (-1, ["D_12", "D_21", "D_13"])],
        "eta_12": [(1, ["D_13", "D_31"]), (-1, [])],
        "eta_21": [(1, ["D_13", "D_31", "D_12"]), (-1, ["D_12"])],
    })
    assert x1 == expected


def test_operator_parsing_and_simplification():
    assert parse_operator("12") == "D_12" and parse_operator("-12") == "A_12"
    assert parse_operator("D12") == "D_12" and parse_operator("A_31") == "A_31"
    assert simplify_chain(("D_12", "A_21", "D_13")) == ("D_13",)
    assert simplify_chain(("A_21", "D_12")) == ()
    assert simplify_chain(("D_12", "D_21")) == ("D_12", "D_21")
    with pytest.raises(ValueError, match="unknown link '11'"):
        parse_operator("D_11")
    with pytest.raises(ValueError, match="cannot parse"):
        parse_operator("Q_12")


def test_algebra():
    a = Combination({"eta_12": [(1.0, ["D_13"])], "eta_13": [(2.0, [])]})
    b = Combination({"eta_12": [(-1.0, ["D_13"])]})
    assert (a + b) == Combination({"eta_13": [(2.0, [])]})
    assert (2 * a).polynomial("eta_13") == {(): 4.0}
    assert (a - a).n_terms() == 0
    # compose: eta -> combination of raw measurements; chain of the outer combination is outermost
    inner = {"eta_12": Combination({"isi_12": [(1.0, ["D_21"])]})}
    comp = a.compose(inner)
    assert comp.polynomial("isi_12") == {("D_13", "D_21"): 1.0}
    assert comp.polynomial("eta_13") == {(): 2.0}
    assert a.left_multiplied(["A_31"]).simplified().polynomial("eta_12") == {(): 1.0}
    assert a.right_multiplied("eta_12", ["D_12"]) == {("D_13", "D_12"): 1.0}
    r = a.reflected()
    assert r.polynomial("eta_13") == {("D_12",): 1.0} and r.reflected() == a
    assert a.rotated(3) == a


def test_chain_path():
    assert chain_path(("D_13", "D_31"), "1") == ("1", "3", "1")
    assert chain_path(("A_12",), "2") == ("1", "2")
    assert chain_path(("D_12",), "1") is None  # D_12 acts on signals at spacecraft 2


def test_user_extension_from_yaml(tmp_path, cat):
    f = tmp_path / "mine.yaml"
    f.write_text(textwrap.dedent("""
        combinations:
          X1_path:
            paths: "12131 -12131"
          X_reflected:
            reflect: X
          my_sagnac:
            components:
              eta_12: [[1, [D_23]]]
              eta_23: [[1, ["31"]]]
              eta_31: [[1, [D_12]]]
              eta_13: [[-1, [D_32]]]
              eta_32: [[-1, [D_21]]]
              eta_21: [[-1, [D_13]]]
    """))
    merged = load_catalogue(extra=[f])
    assert {"X", "X1_path", "X_reflected", "my_sagnac"} <= set(merged)
    assert merged["X_reflected"] == cat["X"].reflected()
    assert merged["my_sagnac"].n_terms() == 6


@pytest.mark.parametrize("entry, message", [
    ({"bad": {"components": {"eta_14": [[1, []]]}}}, "unknown measurement 'eta_14'"),
    ({"bad": {"components": {"laser_12": [[1, []]]}}}, "unknown measurement 'laser_12'"),
    ({"bad": {"components": {"eta_12": [[1, ["D_44"]]]}}}, "unknown link '44'"),
    ({"bad": {"rotate": "nothere"}}, "unknown entry 'nothere'"),
    ({"bad": {"components": {"eta_12": [["x", []]]}}}, "not a real number"),
    ({"bad": {"paths": "1441"}}, "catalogue entry 'bad'"),
    ({"bad": {"components": {}, "paths": "121"}}, "exactly one of"),
])
def test_bad_catalogue_entries_name_the_problem(entry, message):
    with pytest.raises(ValueError, match=message):
        parse_catalogue({"combinations": entry})
    with pytest.raises(ValueError, match="'bad'"):
        parse_catalogue({"combinations": entry})
