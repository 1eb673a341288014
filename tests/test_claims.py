"""Claim tests that can fail: constructed estimates for which claims 3, 6 and 7 PASS and FAIL,
and the overall verdict over the two readings of the requirement."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from tqpipe.study import claims
from tqpipe.estimation import parameter_names
from tqpipe.study.keys import Key

FREQ = np.geomspace(1e-3, 1.0, 20)


def product(per_link: float, flat: float, spread: float = 0.1, peak: int = 15, channel_links: int | None = None,
            estimate_shift: float = 0.0, quadratic: float = 0.0, bias: float = 0.0) -> xr.Dataset:
    """An estimate product with the attributes the claims read."""
    names = parameter_names()
    truth = np.linspace(-3e-3, 3e-3, len(names))
    attrs = {"max_residual_ratio": per_link, "max_residual_ratio_flat": flat, "spread_ratio": spread,
             "spread_ratio_flat": spread, "worst_channel": "X", "worst_channel_flat": "Y",
             "peak_frequency_index": peak, "peak_frequency_index_flat": peak, "fit_ok": 1, "failed_checks": "",
             "ttl_quadratic_magnitude": quadratic, "dws_bias": bias, "coefficient_rms_error": 1e-4}
    if channel_links is not None:
        attrs["channel_links"] = channel_links
    return xr.Dataset({"estimate": ("param", truth + estimate_shift), "sigma": ("param", np.full(len(names), 1e-5)),
                       "truth": ("param", truth)},
                      coords={"param": names, "frequency": FREQ}, attrs=attrs)


def judged(estimates: dict) -> list[claims.Claim]:
    return claims.evaluate_claims(estimates, 21600.0)


def test_overall_verdict_of_the_two_readings():
    assert claims.overall({"per_link_nsf": "PASS", "flat": "PASS"}) == "PASS"
    assert claims.overall({"per_link_nsf": "FAIL", "flat": "FAIL"}) == "FAIL"
    assert claims.overall({"per_link_nsf": "PASS", "flat": "FAIL"}) == "DEPENDS ON THE CONVENTION (passes per_link_nsf)"
    assert claims.overall({"per_link_nsf": "PASS", "flat": "FAIL"}, "flat") == "FAIL"
    assert claims.overall({"per_link_nsf": "UNRELIABLE", "flat": "FAIL"}) == "UNRELIABLE"
    with pytest.raises(ValueError, match="requirement.convention"):
        claims.overall({"per_link_nsf": "PASS", "flat": "FAIL"}, "strict")


def test_claim_1_depends_on_the_convention_when_only_one_reading_passes():
    c = judged({Key("single", "off", "C3_12", "hf"): product(per_link=0.7, flat=1.6)})[0]
    assert c.verdicts == {"per_link_nsf": "PASS", "flat": "FAIL"}
    assert c.verdict.startswith("DEPENDS ON THE CONVENTION") and "per_link_nsf" in c.verdict
    assert claims.evaluate_claims({Key("single", "off", "C3_12", "hf"): product(0.7, 1.6)}, 1.0, "flat")[0].verdict \
        == "FAIL"


def _claim3_case(sym: float, single: float, spread: float) -> claims.Claim:
    est = {}
    for band in ("hf", "lf"):
        est[Key("symmetric", "off", "C3_12", band)] = product(sym, sym, spread)
        est[Key("single", "off", "C3_12", band)] = product(single, single, spread)
    return judged(est)[2]


def test_claim_3_needs_symmetric_worse_than_single_beyond_the_spread():
    # symmetric above the requirement and worse than single by 10 spreads: PASS
    assert _claim3_case(3.0, 2.0, 0.1).verdict == "PASS"
    # above the requirement (what the old test alone asked) but within the spread of single: FAIL
    c = _claim3_case(2.1, 2.0, 0.1)
    assert c.verdict == "FAIL" and c.values["flat"] == pytest.approx(0.1 / np.hypot(0.1, 0.1))
    # worse than single but below the requirement: FAIL
    assert _claim3_case(0.9, 0.5, 0.01).verdict == "FAIL"
    # single missing: not evaluated
    only = {Key("symmetric", "off", "C3_12", b): product(3.0, 3.0) for b in ("hf", "lf")}
    assert judged(only)[2].verdict == "NOT EVALUATED"


def _claim6_case(c14: float, c16: float, spread: float) -> claims.Claim:
    return judged({Key("symmetric", "off", "C3_14", "hf"): product(c14, c14, spread),
                   Key("symmetric", "off", "C28_16", "hf"): product(c16, c16, spread, channel_links=16)})[5]


def test_claim_6_tolerance_comes_from_the_spread():
    # a factor 1.5 apart (inside the old hand-chosen factor 2) but 35 spreads: FAIL
    c = _claim6_case(2.0, 3.0, 0.02)
    assert c.verdict == "FAIL" and c.values["flat"] == pytest.approx(1.0 / np.hypot(0.02, 0.02))
    # a factor 2.5 apart (outside the old factor 2) but within 2 spreads of a noisy pair: PASS
    assert _claim6_case(1.0, 2.5, 1.0).verdict == "PASS"


def _claim7_case(shift_sigma: float, quadratic: float) -> claims.Claim:
    ref = product(1.0, 1.0, quadratic=quadratic)
    biased = product(1.0, 1.0, estimate_shift=shift_sigma * 1e-5, quadratic=quadratic, bias=1e-6)
    return judged({Key("single", "off", "C3_14", "hf"): ref, Key("single", "off", "C3_14", "hf", True): biased})[6]


def test_claim_7_is_judged_only_where_a_bias_can_act():
    assert _claim7_case(1e-11, 0.0).verdict == "NOT INFORMATIVE"
    assert _claim7_case(0.2, 0.1).verdict == "PASS"
    c = _claim7_case(3.0, 30.0)
    assert c.verdict == "FAIL" and c.values["flat"] == pytest.approx(3.0)


def test_unreliable_fit_overrides_both_readings():
    bad = product(0.5, 0.5)
    bad.attrs.update(fit_ok=0, failed_checks="chi2")
    c = judged({Key("single", "off", "C3_12", "hf"): bad})[0]
    assert c.verdicts == {"per_link_nsf": "UNRELIABLE", "flat": "UNRELIABLE"} and "chi2" in c.evidence


def test_spread_claims_over_seeds():
    """With a Monte Carlo, claims 3 and 6 use the seed-to-seed spread of the ratios."""
    rng = np.random.default_rng(1)
    per_seed = {}
    for seed in range(1, 9):
        est = {}
        for band in ("hf", "lf"):
            est[Key("symmetric", "off", "C3_12", band)] = product(3 + rng.normal(0, 0.2), 3 + rng.normal(0, 0.2))
            est[Key("single", "off", "C3_12", band)] = product(1 + rng.normal(0, 0.2), 1 + rng.normal(0, 0.2))
        est[Key("symmetric", "off", "C3_14", "hf")] = product(2 + rng.normal(0, 0.3), 2 + rng.normal(0, 0.3))
        est[Key("symmetric", "off", "C28_16", "hf")] = product(5 + rng.normal(0, 0.3), 5 + rng.normal(0, 0.3),
                                                               channel_links=16)
        per_seed[seed] = est
    out = claims.spread_claims(per_seed)
    assert out[2]["flat"][0] == "PASS" and out[2]["per_link_nsf"][0] == "PASS"
    assert out[5]["flat"][0] == "FAIL"
    assert claims.spread_claims({1: per_seed[1]}) == {}
