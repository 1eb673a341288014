"""The requirement curves: analytic, pinned to a closed-form X2 response, and the frequency
ranges where each of the paper's two readings is the stricter one."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from tqpipe import labels

from tqpipe.physics import noise

from tqpipe.study import requirement
from tqpipe.config import section_defaults, validate_config
from tqpipe.physics.orbits import simulate_orbits
from tqpipe.spectra import tdi_asd, tdi_model_asd
from tqpipe.tdi import load_catalogue
from tqpipe.tdi.response import constant_delays

CAT = load_catalogue()
SECTION = section_defaults("requirement")


@pytest.fixture(scope="module")
def mean_delays():
    cfg = validate_config({})
    orb = simulate_orbits(600.0, 1.0, cfg["orbit"], 1)
    return constant_delays(orb["ltt"].sel(link=list(labels.LINKS)).values)


def closed_form_x2(f: np.ndarray, d: dict) -> np.ndarray:
    r"""X2 for independent unit noise in η_12, η_21, η_13, η_31 with constant, unequal arms:
    X2 = (1 - D_131)(1 - D_12131)... reduces to
    :math:`32\sin^2(\omega(L_{12}+L_{13}))[\sin^2\omega L_{12} + \sin^2\omega L_{13}]`,
    :math:`L_{ij}` the round-trip mean of an arm."""
    w = 2 * np.pi * f
    l12, l13 = (d["12"] + d["21"]) / 2, (d["13"] + d["31"]) / 2
    return 32 * np.sin(w * (l12 + l13)) ** 2 * (np.sin(w * l12) ** 2 + np.sin(w * l13) ** 2)


def test_per_link_curve_matches_closed_form_x2(mean_delays):
    """20 frequencies in 1e-4-1 Hz, nulls of X2 (multiples of 1/(2 L12 + 2 L13), 1/(2L)) excluded:
    within 1 %, here to rounding."""
    f = np.logspace(-4, 0, 20)
    arm = (mean_delays["12"] + mean_delays["21"] + mean_delays["13"] + mean_delays["31"]) / 4
    near_null = np.min(np.abs(f[:, None] * 2 * arm - np.arange(1, 4)[None, :] / 2), axis=1) < 0.01
    f = f[~near_null]
    assert f.size >= 18
    curve = requirement.per_link_asd(CAT["X"], f, mean_delays, SECTION)
    expected = SECTION["level"] * noise.nsf(f, SECTION["f_knee"]) * np.sqrt(closed_form_x2(f, mean_delays))
    np.testing.assert_allclose(curve, expected, rtol=0.01)
    np.testing.assert_allclose(curve, expected, rtol=1e-9)


def test_curve_on_bins_is_the_bin_average_of_the_model(mean_delays):
    """The curve on the residual's bins is what tdi_asd gives on average for noise of that PSD:
    white noise of known PSD through the same estimator agrees within its scatter."""
    fs, n = 5.0, 40000
    f_model, model = tdi_model_asd(lambda f: np.full(f.shape, 4.0), n, fs, fmin=1e-3)
    rng = np.random.default_rng(3)
    f_est, est = tdi_asd(rng.normal(0, np.sqrt(4.0 * fs / 2), n), fs, fmin=1e-3)
    np.testing.assert_array_equal(f_model, f_est)
    np.testing.assert_allclose(model[f_model < 1.0], 2.0, rtol=2e-3)  # the low-pass's power response only
    assert np.median(np.abs(est / model - 1)) < 0.1


def test_curves_are_deterministic_and_per_channel(mean_delays):
    xyz = {c: CAT[c] for c in ("X", "Y", "Z")}
    kw = {"fmin": 1e-4, "fmax": 1.0}
    f1, a = requirement.curves_on_bins(xyz, mean_delays, 86400 * 5, 5.0, SECTION, kw)
    f2, b = requirement.curves_on_bins(xyz, mean_delays, 86400 * 5, 5.0, SECTION, kw)
    np.testing.assert_array_equal(a["per_link_nsf"], b["per_link_nsf"])
    assert a["per_link_nsf"].shape == (3, f1.size)
    np.testing.assert_array_equal(a["flat"], SECTION["flat_level"])
    # unequal arms: Y and Z differ from X, by little
    ratio = a["per_link_nsf"][1] / a["per_link_nsf"][0]
    assert 0.9 < ratio.min() and ratio.max() < 1.1 and not np.allclose(ratio, 1.0, rtol=1e-6)


def test_neither_convention_is_stricter_everywhere(mean_delays):
    """Per link is stricter below a few 10 mHz (X falls as (2 pi f L)^2, the NSF rises as f^-2)
    and laxer over most of 0.1-1 Hz; the ranges come out of the curves."""
    f = np.logspace(-4, 0, 400)
    per_link = requirement.per_link_asd(CAT["X"], f, mean_delays, SECTION)
    flat = np.full_like(f, SECTION["flat_level"])
    ranges = requirement.stricter_ranges(f, per_link, flat)
    first = ranges[0]
    assert first[2] == "per_link_nsf" and 0.03 < first[1] < 0.1
    hf = (f > 0.1) & (f < 1.0)
    assert np.mean(per_link[hf] > flat[hf]) > 0.8
    assert 1.9 < np.min((per_link / flat)[(f > 0.1) & (f < 0.3)]) < 6.5


def test_bad_convention_names_the_key():
    with pytest.raises(ValueError, match="requirement.convention"):
        requirement.check_convention("strict")
    with pytest.raises(Exception, match="requirement.convention"):
        validate_config({"requirement": {"convention": "strict"}})


def test_estimation_layer_generates_no_noise():
    """The estimation package imports nothing from the noise generator (nor the physics layer's noise)."""
    root = Path(requirement.__file__).parent / "estimation"
    for path in root.glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                names = [a.name for a in node.names]
                assert not (node.module in ("..", None) and "noise" in names), path
                assert not (node.module or "").endswith("noise"), path
            if isinstance(node, ast.Import):
                assert not any(a.name.endswith(".noise") for a in node.names), path
