"""GW signals through the chain (tqpipe.physics.gw, tqpipe.study.gw): the link response against
its long-wavelength limit and its frequency form, X against the analytic TDI transfer, the null
channels' suppression, the TTL fit with the reference binary and with a signal in the fit band."""

import numpy as np
import pytest
import xarray as xr

from tqpipe import labels
from tqpipe.config import ConfigError, validate_config
from tqpipe.constants import C, GM_EARTH
from tqpipe.dag import params as stage_params
from tqpipe.dag.validate import build_config
from tqpipe.physics import gw, noise
from tqpipe.physics.closedloop import simulate_jitter
from tqpipe.physics.instrument import simulate_measurements
from tqpipe.physics.orbits import OrbitParams, simulate_orbits, tdi_delays
from tqpipe.spectra import tdi_asd
from tqpipe.study import gw as study_gw
from tqpipe.study.channel import ChannelInputs
from tqpipe.tdi import TdiSettings, load_catalogue, run_tdi

DURATION = 1800.0
FS = 5.0
CHANNELS = ["X", "Y", "Z", "C3_14_r1", "C3_14_r2", "C3_14_r3", "C3_12_r1"]
#: a source the null channels see: in the fit band, 64.7 deg off the constellation's normal
IN_BAND = {"frequency": 0.3, "amplitude": 1.0e-18, "latitude": 60.0}
NOISE_OFF = {s: {"enabled": False} for s in noise.SOURCES}


def _config(**gb):
    return validate_config({"duration": DURATION, "gw": {"enabled": True, "galactic_binary": gb}})


@pytest.fixture(scope="module")
def chain():
    """1/2 h of the default chain (every noise on, single mode, modulation off) with the reference
    binary added to the measurements, and its TDI; plus the measurements without it."""
    cfg = _config()
    orb = simulate_orbits(DURATION, FS, cfg["orbit"], 1)
    jit = simulate_jitter(orb["psi"], FS, DURATION, "single", False, cfg["closed_loop"], 1)
    meas = simulate_measurements(orb, jit, cfg["noise"], cfg["ttl"], cfg["instrument"], 1)
    cat = load_catalogue()

    def tdi(m):
        return run_tdi(m, tdi_delays(orb, m["time"].values, True), FS, CHANNELS,
                       TdiSettings.from_config(cfg["tdi"]), catalogue=cat)

    with_gw = gw.add_gw(meas, orb, cfg["gw"], cfg["orbit"])
    return cfg, orb, jit, meas, with_gw, tdi, cat


def _skeleton_tdi(orb, signal, channels=("X",)):
    """TDI of measurements holding ``signal`` (6, m) in the ISI carriers alone (clock correction off)."""
    n_cut = (orb.sizes["time"] - signal.shape[1]) // 2
    t = orb["time"].values[n_cut: n_cut + signal.shape[1]]
    zeros = np.zeros_like(signal)
    ds = xr.Dataset({name: (("mosa", "time"), v) for name, v in
                     (("isi_carrier", signal), ("tmi_carrier", zeros), ("rfi_carrier", zeros))},
                    coords={"mosa": list(labels.MOSAS), "time": t})
    return run_tdi(ds, tdi_delays(orb, t, False), FS, list(channels), TdiSettings(order=31, clock_correction="off"))


# (a) the link response ----------------------------------------------------------------------

def test_polarisation_basis_is_the_constellation_plane_for_the_reference_source():
    cfg = _config()
    src = gw.GalacticBinary.from_config(cfg["gw"], cfg["orbit"])
    k, e_plus, e_cross = gw.polarization_tensors(src)
    xt, yt = OrbitParams.from_config(cfg["orbit"]).plane_basis()
    np.testing.assert_allclose(k, -OrbitParams.from_config(cfg["orbit"]).normal(), atol=1e-15)
    # psi = 0: e+ = p p - q q with p = y~, q = -x~ (the orbit module's own basis)
    np.testing.assert_allclose(e_plus, np.outer(yt, yt) - np.outer(xt, xt), atol=1e-15)
    np.testing.assert_allclose(e_cross, -(np.outer(yt, xt) + np.outer(xt, yt)), atol=1e-15)
    for e in (e_plus, e_cross):  # transverse, traceless, normalised, orthogonal
        assert abs(np.trace(e)) < 1e-15 and np.abs(e @ k).max() < 1e-15
        assert np.sum(e * e) == pytest.approx(2.0)
    assert abs(np.sum(e_plus * e_cross)) < 1e-15
    assert src.plus_amplitude == pytest.approx(6.4e-23 * (1 + np.cos(np.deg2rad(38.0)) ** 2))
    assert src.cross_amplitude == pytest.approx(2 * 6.4e-23 * np.cos(np.deg2rad(38.0)))


@pytest.mark.parametrize("gb", [{}, {"latitude": 60.0, "polarization": 30.0}, {"frequency": 0.05, "latitude": 60.0}])
def test_link_response_reduces_to_the_long_wavelength_limit(chain, gb):
    r"""s_ij -> -(c d/2) n.h.n at the mid-path retarded time (the 1/(1 - k.n) cancels), with the
    relative error of the midpoint rule, (2 pi f d (1 - k.n))^2/24: 2.1e-5 face-on at 6.22 mHz, up
    to 4x that off the normal, 5e-3 at 0.05 Hz."""
    cfg, orb = _config(**gb), chain[1]
    src = gw.GalacticBinary.from_config(cfg["gw"], cfg["orbit"])
    t = orb["time"].values[50:-50]
    s = gw.link_response(src, orb, t)
    k, e_plus, e_cross = gw.polarization_tensors(src)
    geo = gw.link_geometry(orb, t)
    w = 2 * np.pi * src.frequency
    for m, link in enumerate(labels.MOSAS):
        g = geo[link]
        d = t - g["te"]
        xi_mid = t - d / 2 - (g["xr"] + g["xe"]) @ k / (2 * C)
        hp, hc = src.strain(xi_mid)
        h_nn = np.einsum("ta,ab,tb->t", g["n"], e_plus, g["n"]) * hp + np.einsum("ta,ab,tb->t", g["n"], e_cross, g["n"]) * hc
        lw = -0.5 * C * d * h_nn
        err = np.abs(s[m] - lw).max() / np.abs(lw).max()
        bound = (w * d.max() * (1 - g["n"] @ k).max()) ** 2 / 24
        print(f"{gb} {link}: long-wavelength limit to {err:.2e} (midpoint rule {bound:.2e})")
        assert bound / 2 < err < 1.1 * bound + 1e-9
    if not gb:  # face-on: k.n = 0 to rounding (the orbit lies in the transverse plane)
        assert max(np.abs(geo[link]["n"] @ k).max() for link in labels.MOSAS) < 1e-14


@pytest.mark.parametrize("frequency, tol", [(6.22e-3, 3e-3), (0.02, 1e-3)])
def test_link_response_rate_is_the_fractional_frequency_response(chain, frequency, tol):
    """d s_ij/dt = c y_ij with y_ij = [H(xi_e) - H(xi_r)] / (2 (1 - k.n)) (the form lisagwresponse
    gives and lisainstrument adds as nu y_ij to the received beam): a path that grows delays the
    distant beam, so the ISI (distant minus local) falls. Equal to O(2 Omega/w): s is the exact
    path integral of each photon, and the arm turns at Omega (2 Omega/w = 1.0e-3 at 6.22 mHz,
    3.2e-4 at 0.02 Hz); the central difference adds (w/fs)^2/6 (1e-5, 1e-4)."""
    cfg, orb = _config(frequency=frequency, latitude=40.0, polarization=20.0), chain[1]
    src = gw.GalacticBinary.from_config(cfg["gw"], cfg["orbit"])
    t = orb["time"].values[50:-50]
    s = gw.link_response(src, orb, t)
    k, e_plus, e_cross = gw.polarization_tensors(src)
    geo = gw.link_geometry(orb, t)
    for m, link in enumerate(labels.MOSAS):
        g = geo[link]

        def h_nn(xi):
            hp, hc = src.strain(xi)
            return np.einsum("ta,ab,tb->t", g["n"], e_plus, g["n"]) * hp + np.einsum("ta,ab,tb->t", g["n"], e_cross, g["n"]) * hc

        y = (h_nn(g["te"] - g["xe"] @ k / C) - h_nn(t - g["xr"] @ k / C)) / (2 * (1 - g["n"] @ k))
        rate = np.gradient(s[m], 1 / FS)
        err = np.abs(rate[1:-1] - C * y[1:-1]).max() / np.abs(C * y).max()
        assert err < tol, (link, err)
    print(f"{frequency} Hz: ds/dt = c y to {err:.1e}")


# (b) X against the analytic TDI transfer -----------------------------------------------------

def test_x_amplitude_is_the_analytic_second_generation_transfer():
    r"""Circular orbit (equal arms L = sqrt(3) R), circularly polarised face-on wave (iota = 0):
    |X| = (c sin(w d/2)/w) 2A x 2 cos(w' d/2) x sqrt(3) x 4 sin(w' d) sin(2 w' d), with w' = w - 2 Omega
    (the constellation turns at Omega = sqrt(GM/R^3), the arm pattern at 2 Omega); constant."""
    cfg = validate_config({"duration": DURATION, "orbit": {"eccentricity": 0.0},
                           "gw": {"enabled": True, "galactic_binary": {"inclination": 0.0}}})
    orb = simulate_orbits(DURATION, FS, cfg["orbit"], 1)
    src = gw.GalacticBinary.from_config(cfg["gw"], cfg["orbit"])
    t = orb["time"].values[100:-100]
    td = _skeleton_tdi(orb, gw.link_response(src, orb, t))
    x, tt = td["tdi"].sel(channel="X").values, td["time"].values
    r = cfg["orbit"]["radius"]
    d, w = np.sqrt(3) * r / C, 2 * np.pi * src.frequency
    wp = w - 2 * np.sqrt(GM_EARTH / r**3)
    expected = (C * np.sin(w * d / 2) / w) * 2 * src.amplitude * 2 * np.cos(wp * d / 2) * np.sqrt(3) \
        * 4 * np.sin(wp * d) * np.sin(2 * wp * d)
    design = np.stack([np.cos(wp * tt), np.sin(wp * tt)], axis=1)
    coef, *_ = np.linalg.lstsq(design, x, rcond=None)
    resid = x - design @ coef
    print(f"X amplitude {np.hypot(*coef):.6e} m, analytic {expected:.6e} m, ratio - 1 = {np.hypot(*coef) / expected - 1:.1e}")
    assert np.hypot(*coef) == pytest.approx(expected, rel=1e-6)
    assert np.abs(resid).max() < 1e-6 * expected  # constant amplitude, one frequency


def test_x_of_the_reference_binary_follows_the_equal_arm_transfer(chain):
    """Default (eccentric) orbit, iota = 38 deg: X(t) = 4 sin(w d) sin(2 w d) L [H_13 - H_12](t - 4d)
    in the long-wavelength limit, to 1 % (arm breathing 0.2 %, the 2 Omega rotation 0.1 %)."""
    cfg, orb = chain[0], chain[1]
    src = gw.GalacticBinary.from_config(cfg["gw"], cfg["orbit"])
    t = orb["time"].values[100:-100]
    td = _skeleton_tdi(orb, gw.link_response(src, orb, t))
    x, tt = td["tdi"].sel(channel="X").values, td["time"].values
    d = float(orb["ltt"].values.mean())
    w = 2 * np.pi * src.frequency
    _, e_plus, e_cross = gw.polarization_tensors(src)
    pos = orb["position"].sel(time=tt, method="nearest").values
    hp, hc = src.strain(tt - 4 * d)

    def h_arm(j):
        n = pos[j - 1] - pos[0]
        n /= np.linalg.norm(n, axis=1)[:, None]
        return np.einsum("ta,ab,tb->t", n, e_plus, n) * hp + np.einsum("ta,ab,tb->t", n, e_cross, n) * hc

    expected = 4 * np.sin(w * d) * np.sin(2 * w * d) * C * d * (h_arm(3) - h_arm(2))
    err = np.sqrt(np.mean((x - expected) ** 2) / np.mean(expected**2))
    print(f"X rms {np.sqrt(np.mean(x ** 2)):.4e} m, equal-arm prediction off by {err:.2e} rms")
    assert err < 0.01


# (c) the null channels ------------------------------------------------------------------------

def test_null_channels_suppress_the_reference_binary(chain):
    """C3_14 keeps < 1e-3 of the binary's rms in X (measured 1.6e-4 to 2.5e-4; the face-on wave
    reaches these Sagnac-like channels only through the arms' asymmetry); a source off the normal,
    in the fit band, leaks ~0.2."""
    cfg, orb, jit, meas, with_gw, tdi, cat = chain
    inputs = ChannelInputs(orb, jit, with_gw, tdi(with_gw))
    sig = study_gw.signal_tdi(inputs, cfg["gw"], cfg["orbit"], cfg["tdi"], cat)
    rms = {c: float(np.sqrt(np.mean(sig["tdi"].sel(channel=c).values ** 2))) for c in CHANNELS}
    leak = {c: rms[c] / rms["X"] for c in CHANNELS if c.startswith("C3_")}
    print("leakage of RX J0806.3+1527:", {c: f"{v:.2e}" for c, v in leak.items()})
    assert max(leak.values()) < 1e-3
    off = _config(**IN_BAND)
    src = gw.GalacticBinary.from_config(off["gw"], off["orbit"])
    td = _skeleton_tdi(orb, gw.link_response(src, orb, orb["time"].values[100:-100]), ("X", "C3_14_r1"))
    r = np.sqrt(np.mean(td["tdi"].sel(channel="C3_14_r1").values ** 2) / np.mean(td["tdi"].sel(channel="X").values ** 2))
    print(f"leakage of the in-band source into C3_14_r1: {r:.3f}")
    assert 0.05 < r < 1.0


# (d) the reference binary and the fit -----------------------------------------------------------

def test_reference_binary_leaves_the_fit_and_keeps_its_amplitude(chain):
    cfg, orb, jit, meas, with_gw, tdi, cat = chain
    td = tdi(with_gw)
    inputs = ChannelInputs(orb, jit, with_gw, td)
    # the paired run: the data minus the signal's TDI are the data simulated without it, to the
    # float64 rounding of the ISI carriers (their laser phase reaches metres, one ulp ~1e-15 m,
    # the GW's ISI term is 9e-15 m): measured 4 ulp at most, 1e-4 of the noise rms in X
    sig = study_gw.signal_tdi(inputs, cfg["gw"], cfg["orbit"], cfg["tdi"], cat)
    quiet, plain = study_gw.without_signal(td, sig)["tdi"].values, tdi(meas)["tdi"].values
    ulp = np.spacing(np.abs(meas["isi_carrier"].values).max())
    assert np.abs(quiet - plain).max() < 16 * ulp
    assert np.all(np.sqrt(np.mean((quiet - plain) ** 2, axis=1)) < 1e-3 * np.sqrt(np.mean(plain**2, axis=1)))
    cmp = study_gw.compare(inputs, cat, cfg["gw"], cfg["orbit"], cfg["estimation"], cfg["tdi"])
    text = study_gw.gw_csv(cmp)
    print(text)
    assert np.abs(cmp.shift).max() < 0.1
    assert abs(cmp.retention - 1.0) < 0.01
    assert max(cmp.leakage[c] for c in ("C3_14_r1", "C3_14_r2", "C3_14_r3")) < 1e-3
    rows = {(r["kind"], r["item"]): r for r in study_gw.gw_rows(cmp)}
    assert text.splitlines()[0] == ",".join(study_gw.COLUMNS)
    assert rows[("check", "shift_below_0.1_sigma")]["value"] == "true"
    assert rows[("check", "retention_within_1_percent")]["value"] == "true"
    assert len([k for k in rows if k[0] == "shift"]) == 48 + 1
    assert rows[("source", "frequency")]["value"] == "0.00622"
    # the noisy amplitude agrees with the injected one within its own sigma (weak: SNR < 1 in 1/2 h)
    for est, sigma, _ in (cmp.before, cmp.after):
        assert abs(est - 1.0) < 4 * sigma
    # X after the subtraction as the table rebuilds it is the estimate's: same ASD in X
    series = study_gw._x_after(inputs, sig, cmp.estimate["estimate"].values[None], cfg["estimation"], cfg["tdi"], cat)
    band = cfg["estimation"]["asd_band"]
    f, after = tdi_asd(series["x"] - series["models"][0], FS, fmin=band[0], fmax=band[1])
    np.testing.assert_allclose(after, cmp.estimate["after_asd"].sel(channel="X").values, rtol=0.02)


# (e) a signal in the null channel on purpose ------------------------------------------------

def test_a_signal_in_the_fit_band_moves_the_fit_by_many_sigma(chain):
    cfg, orb, jit, meas, _, tdi, cat = chain
    loud = _config(**IN_BAND)
    with_gw = gw.add_gw(meas, orb, loud["gw"], loud["orbit"])
    cmp = study_gw.compare(ChannelInputs(orb, jit, with_gw, tdi(with_gw)), cat, loud["gw"], loud["orbit"],
                           loud["estimation"], loud["tdi"])
    print(f"in-band source: fit moves by up to {np.abs(cmp.shift).max():.3g} sigma; C3_14 leakage "
          f"{cmp.leakage['C3_14_r1']:.3f}, SNR there {cmp.null_snr['C3_14_r1']:.3g}; retention {cmp.retention:.5f}")
    assert np.abs(cmp.shift).max() > 5.0
    assert cmp.null_snr["C3_14_r1"] > 20
    rows = {(r["kind"], r["item"]): r for r in study_gw.gw_rows(cmp)}
    assert rows[("check", "shift_below_0.1_sigma")]["value"] == "false"


# default off, config, stage ----------------------------------------------------------------

def test_off_changes_nothing():
    cfg = build_config({})
    assert cfg["gw"]["enabled"] is False
    assert "gw" not in stage_params.measurement_params(cfg)
    on = stage_params.measurement_params(build_config({"gw": {"enabled": True}}))
    assert on["gw"]["galactic_binary"]["longitude"] == cfg["orbit"]["source_longitude"]
    assert on["gw"]["galactic_binary"]["latitude"] == cfg["orbit"]["source_latitude"]
    ds = xr.Dataset({"isi_carrier": (("mosa", "time"), np.zeros((6, 3)))})
    assert gw.add_gw(ds, None, {"enabled": False}) is ds
    assert gw.add_gw(ds, None, None) is ds


def test_gw_enters_the_isi_carrier_and_sideband_only(chain):
    cfg, orb, jit = chain[0], chain[1], chain[2]
    meas = simulate_measurements(orb, jit, NOISE_OFF, cfg["ttl"], cfg["instrument"], 1)
    with_gw = gw.add_gw(meas, orb, stage_params.gw_section(cfg))
    signal = gw.link_response(gw.GalacticBinary.from_config(cfg["gw"], cfg["orbit"]), orb, meas["time"].values)
    for name in ("isi_carrier", "isi_sideband"):
        np.testing.assert_allclose((with_gw[name] - meas[name]).values, signal, rtol=0,
                                   atol=1e-9 * np.abs(signal).max())
    for name in ("tmi_carrier", "rfi_carrier", "tmi_sideband", "rfi_sideband", "ttl_true"):
        np.testing.assert_array_equal(with_gw[name].values, meas[name].values)
    assert with_gw.attrs["gw_frequency"] == 6.22e-3 and with_gw.attrs["gw_latitude"] == pytest.approx(-4.7)
    assert "gw_frequency" not in meas.attrs  # the input product is left as it was
    with pytest.raises(ValueError, match="orbit config"):
        gw.GalacticBinary.from_config({"enabled": True})


@pytest.mark.parametrize("override, key", [
    ({"galactic_binary": {"frequency": 2.0}}, "gw.galactic_binary.frequency"),
    ({"galactic_binary": {"amplitude": 0.0}}, "gw.galactic_binary.amplitude"),
    ({"report": {"band": "nope"}}, "gw.report.band"),
    ({"report": {"channel": "C9_99"}}, "gw.report.channel"),
])
def test_config_errors_name_the_key(override, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        build_config({"gw": {"enabled": True, **override}})


def test_the_stages_carry_the_signal_to_the_table(tmp_path):
    """Orbits, jitter, measurements (GW and a gap), TDI and the gw stage through their stage
    functions and files, noiseless: the ISI gains exactly the link response outside the gap and
    nothing inside it; the table is written; a measurement file without the signal is refused."""
    from tqpipe import stages
    from tqpipe.io import DataContractError
    from tqpipe.stages.gw import run_gw

    noise_off = {s: {"enabled": False} for s in noise.SOURCES}
    cfg = validate_config({"duration": 400.0, "noise": noise_off, "gw": {"enabled": True},
                           "instrument": {"gaps": [{"start": 200.0, "length": 20.0}]},
                           "tdi": {"channels": ["X", "Y", "Z", "C3_14_r1", "C3_14_r2", "C3_14_r3"]},
                           "estimation": {"edge_tolerance": 1.0e-2}})
    f = {k: tmp_path / f"{k}.nc" for k in ("orbits", "jitter", "measurements", "plain", "tdi")}
    stages.run_orbits(stage_params.orbit_params(cfg), f["orbits"])
    stages.run_jitter(stage_params.jitter_params(cfg), f["orbits"], "single", "off", f["jitter"])
    stages.run_measurements(stage_params.measurement_params(cfg), f["orbits"], f["jitter"], f["measurements"])
    plain_params = stage_params.measurement_params(dict(cfg, gw=dict(cfg["gw"], enabled=False)))
    stages.run_measurements(plain_params, f["orbits"], f["jitter"], f["plain"])
    meas, plain = stages.read_measurements(f["measurements"]), stages.read_measurements(f["plain"])
    orb = stages.read_orbits(f["orbits"])
    signal = gw.link_response(gw.GalacticBinary.from_config(cfg["gw"], cfg["orbit"]), orb, meas["time"].values)
    valid = meas["valid"].values.astype(bool)
    diff = (meas["isi_carrier"] - plain["isi_carrier"]).values
    np.testing.assert_allclose(diff[:, valid], signal[:, valid], rtol=0, atol=1e-9 * np.abs(signal).max())
    assert not diff[:, ~valid].any() and (~valid).sum() == 100
    stages.run_tdi_stage(stage_params.tdi_params(cfg), f["orbits"], f["measurements"], f["tdi"])
    inputs = {k: f[k] for k in ("orbits", "jitter", "measurements", "tdi")}
    run_gw(stage_params.gw_params(cfg), inputs, tmp_path / "gw.csv")
    rows = {(r["kind"], r["item"]): r for r in
            (dict(zip(study_gw.COLUMNS, line.split(","))) for line in (tmp_path / "gw.csv").read_text().splitlines()[1:])}
    assert rows[("estimate", "variant")]["value"] == "single_off_C3_14_hf"
    assert rows[("check", "shift_below_0.1_sigma")]["value"] == "true"
    with pytest.raises(DataContractError, match="no GW signal"):
        run_gw(stage_params.gw_params(cfg), {**inputs, "measurements": f["plain"]}, tmp_path / "x.csv")
    other = dict(cfg, gw={**cfg["gw"], "galactic_binary": {**cfg["gw"]["galactic_binary"], "amplitude": 1e-22}})
    with pytest.raises(DataContractError, match="amplitude"):
        run_gw(stage_params.gw_params(other), inputs, tmp_path / "x.csv")
