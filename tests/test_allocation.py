"""The DWS allocation (tqpipe.study.allocation): closed-form scales that meet a requirement exactly,
their scaling with data length and floor, unreachable cases and the table."""

import numpy as np
import pytest
import xarray as xr

from tqpipe.study.allocation import (COLUMNS, Reference, allocation_csv, allocation_rows, allowed_scales,
                                     product_allocation)
from tqpipe.study.keys import Key

N = 40


def _spectra():
    """Error, floor, TTL PSDs and a requirement ASD on N bins (the same at every call), the floor
    above the requirement somewhere."""
    rng = np.random.default_rng(7)
    r = np.full(N, 3e-13)
    e = (rng.uniform(0.01, 0.3, N) * r) ** 2
    f = (rng.uniform(0.2, 2.0, N) * r) ** 2
    s = (rng.uniform(0.5, 30.0, N) * r) ** 2
    return e, f, s, r


def test_the_direct_allocation_meets_the_requirement_exactly_at_its_limiting_bin():
    e, f, s, r = _spectra()
    u = allowed_scales(e, f, s, r, 1.0)["direct"]
    q2 = u.min()
    ratio = (e + q2 * f) / r**2
    assert ratio.max() == pytest.approx(1.0, rel=1e-12)
    assert np.argmax(ratio) == np.argmin(u)
    # 10 % more noise than the allocation fails the requirement: the constructed FAIL
    assert ((e + 1.21 * q2 * f) / r**2).max() > 1.0


def test_more_data_allows_more_noise_and_a_four_times_higher_floor_halves_the_allocation():
    e, f, s, r = _spectra()
    u1 = allowed_scales(e, f, s, r, 1.0)["direct"].min()
    u10 = allowed_scales(e, f, s, r, 10.0)["direct"].min()
    assert u10 > u1
    # without estimation error the allocation is the floor's alone and scales exactly with it
    zero = np.zeros(N)
    a = allowed_scales(zero, f, s, r, 1.0)["direct"].min()
    b = allowed_scales(zero, 4 * f, s, r, 1.0)["direct"].min()
    assert np.sqrt(b / a) == pytest.approx(0.5, rel=1e-12)


def test_the_wiener_allocations_solve_their_own_residual_and_allow_at_least_the_direct_one():
    e, f, s, r = _spectra()
    out = allowed_scales(e, f, s, r, 1.0)
    u = out["wiener_sensing"].min()
    p = e + u * f
    assert (s * p / (s + p) / r**2).max() == pytest.approx(1.0, rel=1e-10)
    assert u >= out["direct"].min()
    c2 = out["wiener_magnitude"]
    finite = np.isfinite(c2)
    # at c², 1/(c² S) + 1/(E + c² F) = 1/r² bin by bin
    lhs = 1 / (c2[finite] * s[finite]) + 1 / (e[finite] + c2[finite] * f[finite])
    np.testing.assert_allclose(lhs * r[finite] ** 2, 1.0, rtol=1e-10)


def test_an_error_term_above_the_requirement_leaves_no_allocation():
    e, f, s, r = _spectra()
    e[5] = 2.0 * r[5] ** 2
    out = allowed_scales(e, f, s, r, 1.0)
    assert out["direct"][5] == 0.0 and out["wiener_sensing"][5] == 0.0
    assert allowed_scales(e, f, s, r, 4.0)["direct"][5] > 0.0  # four times the data: reached
    assert 0.0 < out["wiener_magnitude"][5] < np.inf  # small coefficients leave little TTL to subtract


def test_bad_spectra_are_refused_with_what_is_wrong():
    e, f, s, r = _spectra()
    with pytest.raises(ValueError, match="differ in shape"):
        allowed_scales(e[:-1], f, s, r, 1.0)
    with pytest.raises(ValueError, match="tau"):
        allowed_scales(e, f, s, r, 0.0)
    with pytest.raises(ValueError, match="non-negative"):
        allowed_scales(-e, f, s, r, 1.0)
    with pytest.raises(ValueError, match="magnification"):
        Reference(1e-8, 0.0, 3e-3)


def _product(error_factor=1.0, floor_factor=1.0):
    e, f, s, r = _spectra()
    ch, fr = ["X", "Y", "Z"], np.geomspace(1e-3, 1.0, N)
    three = lambda a: np.array([a, 1.1 * a, 0.9 * a])  # noqa: E731
    return xr.Dataset(
        {"bound_error_asd": (("bound", "channel", "frequency"), np.array([three(np.sqrt(e * error_factor))] * 2)),
         "bound_floor_asd": (("channel", "frequency"), three(np.sqrt(f * floor_factor))),
         "ttl_asd": (("channel", "frequency"), three(np.sqrt(s))),
         "requirement_asd": (("channel", "frequency"), three(r) * 2),
         "requirement_flat_asd": (("channel", "frequency"), three(r)),
         "bound_duration": (("bound",), np.array([21600.0, 21600.0])),
         "bound_channels": (("bound",), np.array(["C3_12_r1+C3_12_r2+C3_12_r3"] * 2))},
        coords={"bound": ["band", "fd"], "channel": ch, "frequency": fr}, attrs={"band": "hf"})


REF = Reference(1e-8, 300.0, 3e-3)


def test_the_three_axes_of_a_direct_allocation_are_one_scale():
    one = product_allocation(_product(), "fd", 1.0, "flat", "direct", REF)
    q = one["sensing_scale"]
    assert one["dws_asd_max"] == pytest.approx(q * 1e-8)
    assert one["magnification_min"] == pytest.approx(300.0 / q)
    assert one["magnitude_max"] == pytest.approx(q * 3e-3)
    # the floor's scale is exact: a floor four times higher (in power) halves every allocation
    half = product_allocation(_product(error_factor=0.0, floor_factor=4.0), "fd", 1.0, "flat", "direct", REF)
    full = product_allocation(_product(error_factor=0.0), "fd", 1.0, "flat", "direct", REF)
    assert half["sensing_scale"] / full["sensing_scale"] == pytest.approx(0.5, rel=1e-12)


def test_the_table_has_every_bound_reading_subtraction_and_day_and_names_the_claim():
    products = {Key("single", "off", "C3_12", "hf", False): _product(),
                Key("single", "off", "C3_12", "hf", True): _product()}  # a DWS-bias check: left out
    rows = allocation_rows(products, REF, [1.0, 3.0, 10.0])
    assert len(rows) == 2 * 2 * 2 * 3
    assert {r["claims"] for r in rows if r["band"] == "hf"} == {"1"}
    assert {r["claims"] for r in rows if r["band"] == "fd"} == {""}
    text = allocation_csv(products, REF, [1.0])
    assert text.splitlines()[0] == ",".join(COLUMNS)
    assert allocation_csv({}, REF, [1.0]).strip() == ",".join(COLUMNS)
    with pytest.raises(ValueError, match="allocation_days"):
        allocation_rows(products, REF, [0.0])


def _tabulated(product, power):
    """``product`` with its error term tabulated as E(s) = E(1) s^power over the sensing scale."""
    scales = np.geomspace(0.1, 10.0, 41)
    err = product["bound_error_asd"].values
    table = np.sqrt(err[:, None] ** 2 * scales[None, :, None, None] ** power)
    return product.assign_coords(sensing_scale=scales).assign(
        bound_error_scaled_asd=(("bound", "sensing_scale", "channel", "frequency"), table))


def test_a_tabulated_error_term_that_does_not_move_gives_the_closed_form():
    fixed = product_allocation(_product(), "fd", 3.0, "flat", "direct", REF)
    table = product_allocation(_tabulated(_product(), 0.0), "fd", 3.0, "flat", "direct", REF)
    assert table["sensing_scale"] == pytest.approx(fixed["sensing_scale"], rel=1e-2)  # the fine grid's step
    assert table["magnitude_scale"] == fixed["magnitude_scale"]


def test_an_error_term_that_falls_with_the_sensing_noise_allows_less_of_it_below_the_simulated_one():
    """E(s) = E(1)/s (more sensing noise in the regressors, more Fisher information): below the
    simulated noise the error term is larger than held fixed, so the sensing axis allows less;
    the magnitude axis, at s = 1, is unchanged; the bound the map predicts at the allocation
    meets the requirement."""
    from tqpipe.study.allocation import bound_psd

    ds = _tabulated(_product(error_factor=3.0), -1.0)
    fixed = product_allocation(_product(error_factor=3.0), "fd", 1.0, "flat", "direct", REF)
    moving = product_allocation(ds, "fd", 1.0, "flat", "direct", REF)
    assert 0.0 < moving["sensing_scale"] < fixed["sensing_scale"] * 0.99 < 0.99
    assert moving["magnitude_scale"] == fixed["magnitude_scale"]
    tau = 86400.0 / 21600.0
    at = bound_psd(ds, "fd", sensing_scale=moving["sensing_scale"], tau=tau)["direct"]
    ratio = np.sqrt(at) / ds["requirement_flat_asd"].values
    assert 0.98 < ratio.max() <= 1.0 + 1e-9


def test_the_rescaled_covariances_keep_an_ill_scaled_fisher_matrix():
    """Constants and drifts differ by 1e5 in the units of θ and are nearly collinear: C(s) must
    be the inverse of C⁻¹ + (s²−1)N_ee to working precision. A plain inverse of the inverse in
    those units is off by a factor of several (measured 4.3 and 1.8 on this case): the constructed
    failure the unit-diagonal form avoids."""
    from scipy import linalg

    from tqpipe.study.feasibility import _scaled_covariances

    rng = np.random.default_rng(3)
    scale = np.repeat([1.0, 1e5], 24)
    base = rng.standard_normal((400, 48))
    base[:, 24:] = 0.99 * base[:, :24] + 0.01 * rng.standard_normal((400, 24))
    a = base * scale
    normal = a.T @ a
    e = 0.01 * rng.standard_normal((400, 48)) * scale
    n_ee = e.T @ e
    cov = np.linalg.inv(normal)
    for s, c in zip((0.9, 2.0), _scaled_covariances(cov, n_ee, np.zeros((48, 48)), np.array([0.9, 2.0]))):
        target = normal + (s * s - 1) * n_ee
        d = np.sqrt(np.diag(target))
        exact = np.diag(np.linalg.inv(target / np.outer(d, d))) / d**2
        np.testing.assert_allclose(np.diag(c), exact, rtol=1e-8)
        plain = np.diag(linalg.pinvh(linalg.pinvh(cov) + (s * s - 1) * n_ee))
        assert np.max(np.abs(plain / exact - 1)) > 0.5


def test_scales_where_n_is_not_positive_definite_are_cut_from_the_table():
    from tqpipe.study.feasibility import _scaled_covariances, _valid_table, sensing_scales

    SENSING_SCALES = sensing_scales(0.1, 10.0, 41)

    rng = np.random.default_rng(4)
    a = rng.standard_normal((300, 48))
    normal = a.T @ a
    # all the information from the sensing noise: removing it (s < 1) leaves N(s) indefinite
    covs = _scaled_covariances(np.linalg.inv(normal), 1.5 * normal, np.zeros((48, 48)), SENSING_SCALES)
    assert covs[0] is None and covs[-1] is not None
    table = np.ones((SENSING_SCALES.size, 3, 5))
    table[:5] = np.nan
    scales, kept = _valid_table([table, table], SENSING_SCALES)
    assert scales[0] == SENSING_SCALES[5] and scales[-1] == SENSING_SCALES[-1]
    assert np.all(np.isfinite(kept)) and kept.shape == (2, SENSING_SCALES.size - 5, 3, 5)
    assert _valid_table([table, None], SENSING_SCALES) is None


def test_an_allocation_beyond_the_table_is_flagged_and_no_reference_gives_a_header():
    ds = _tabulated(_product(error_factor=0.0, floor_factor=1e-6), 0.0)
    one = product_allocation(ds, "fd", 1.0, "flat", "direct", REF)
    assert one["sensing_at_table_edge"] == 1 and one["sensing_scale"] == pytest.approx(10.0)
    assert allocation_csv({Key("single", "off", "C3_12", "hf", False): _product()}, None, [1.0]).strip() \
        == ",".join(COLUMNS)
