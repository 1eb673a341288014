"""Orbit stage physics (``docs/stages.md``: breathing, light travel times, checks)."""

import numpy as np
import pytest

from tqpipe import labels
from tqpipe.constants import C, GM_EARTH
from tqpipe.physics.orbits import OrbitParams, sc_state, simulate_orbits, time_grid

DAY = 86400.0


@pytest.fixture(scope="module")
def long_orbit():
    """A bit more than one orbital period, coarsely sampled."""
    return simulate_orbits(4 * DAY, 1 / 60, {}, seed=1)


@pytest.fixture(scope="module")
def short_orbit():
    return simulate_orbits(3600.0, 5.0, {}, seed=1)


def test_arm_length_and_light_travel_time(long_orbit):
    assert long_orbit["armlength"].mean() == pytest.approx(np.sqrt(3) * 1e8, rel=1e-3)
    assert long_orbit["ltt"].mean() == pytest.approx(0.5777, rel=1e-3)


def test_period_is_keplers():
    p = OrbitParams.from_config({})
    assert p.period == pytest.approx(2 * np.pi * np.sqrt(1e24 / GM_EARTH), rel=1e-12)
    t = np.array([1234.5])
    for sc in (1, 2, 3):
        x0, v0 = sc_state(p, sc, t)
        x1, v1 = sc_state(p, sc, t + p.period)
        assert np.max(np.abs(x1 - x0)) < 1e-6 * 1e8
        assert np.max(np.abs(v1 - v0)) < 1e-6 * 2e3


def test_plane_normal_points_at_rx_j0806(long_orbit):
    lam, beta = np.deg2rad(120.4), np.deg2rad(-4.7)
    source = np.array([np.cos(lam) * np.cos(beta), np.sin(lam) * np.cos(beta), np.sin(beta)])
    pos = long_orbit["position"].values
    # normal from the simulated positions themselves: r1 x r2 at several epochs
    for n in (0, 1000, 3000):
        normal = np.cross(pos[0, n], pos[1, n])
        normal /= np.linalg.norm(normal)
        assert np.arccos(min(1.0, abs(normal @ source))) < 1e-6


def test_breathing_with_default_eccentricity(long_orbit):
    va = np.rad2deg(long_orbit["vertex_angle"].values)
    assert np.all(np.abs(va - 60) <= 0.1 + 1e-9)
    assert np.max(np.abs(va - 60)) > 0.08  # it does breathe, by about the paper's 0.1 deg
    # angles of a triangle sum to 180 deg (planar geometry check)
    np.testing.assert_allclose(va.sum(axis=0), 180.0, atol=1e-9)
    arm = long_orbit["armlength"].values
    rate = np.gradient(arm, long_orbit["time"].values, axis=1)
    assert 1.0 < np.max(np.abs(rate)) < 10.0  # a few m/s
    psi = np.rad2deg(long_orbit["psi"].values)
    for n, mosa in enumerate(labels.MOSAS):
        assert np.all(np.abs(np.abs(psi[n]) - 30) <= 0.05 + 1e-9)
        assert np.all(np.sign(psi[n]) == (1 if labels.is_left(mosa) else -1))


def test_circular_orbit_has_no_breathing():
    ds = simulate_orbits(DAY, 1 / 600, {"eccentricity": 0.0}, seed=1)
    np.testing.assert_allclose(np.rad2deg(ds["vertex_angle"].values), 60.0, atol=1e-9)


def test_light_travel_time_solves_the_light_cone(short_orbit):
    p = OrbitParams.from_config({})
    t = short_orbit["time"].values[::500]
    for n, link in enumerate(labels.LINKS):
        i, j = int(labels.receiver(link)), int(labels.emitter(link))
        d = short_orbit["ltt"].values[n, ::500]
        xi, _ = sc_state(p, i, t)
        xj, _ = sc_state(p, j, t - d)
        np.testing.assert_allclose(np.linalg.norm(xi - xj, axis=1), C * d, rtol=1e-12)


def test_ltt_rate_matches_finite_difference(long_orbit):
    t = long_orbit["time"].values
    ltt = long_orbit["ltt"].values
    fd = np.gradient(ltt, t, axis=1)[:, 1:-1]
    rate = long_orbit["ltt_rate"].values[:, 1:-1]
    assert np.max(np.abs(rate)) > 5e-9  # breathing makes d drift at ~1e-8
    np.testing.assert_allclose(rate, fd, atol=1e-4 * np.max(np.abs(rate)))


def test_ranging_biases():
    ds = simulate_orbits(600.0, 1.0, {}, seed=7)
    b = ds["ranging_bias"].values
    assert np.all(np.abs(b) <= 3e-9) and len(set(b)) == 6
    np.testing.assert_array_equal(b, simulate_orbits(600.0, 1.0, {}, seed=7)["ranging_bias"].values)
    const = simulate_orbits(600.0, 1.0, {"ranging_bias": {"distribution": "constant"}}, seed=7)
    np.testing.assert_array_equal(const["ranging_bias"].values, 3e-9)


@pytest.mark.parametrize("cfg, key", [({"radius": -1.0}, "orbit.radius"),
                                       ({"eccentricity": 1.5}, "orbit.eccentricity")])
def test_bad_orbit_parameters(cfg, key):
    with pytest.raises(ValueError, match=key):
        simulate_orbits(600.0, 1.0, cfg, seed=1)


def test_time_grid():
    t = time_grid(2.0, 5.0)
    np.testing.assert_array_equal(t, np.arange(10) / 5.0)
    with pytest.raises(ValueError, match="fs"):
        time_grid(1.0, 0.0)
