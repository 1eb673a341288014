"""End-to-end estimation physics: the chain orbits -> jitter -> measurements -> TDI -> fit."""

import numpy as np
import pytest

from tqpipe.physics import noise
from tqpipe.study.channel import ChannelInputs, estimate_channel, estimate_variant
from tqpipe.physics.closedloop import noise_only_jitter, simulate_jitter
from tqpipe.config import validate_config
from tqpipe.physics.defects import apply_defects
from tqpipe.physics.instrument import simulate_measurements
from tqpipe.physics.orbits import simulate_orbits
from tqpipe.study.keys import Key
from tqpipe.study.summary import claims, summary_csv
from tqpipe.physics.orbits import tdi_delays
from tqpipe.tdi import TdiSettings, load_catalogue, run_tdi

DURATION = 3600.0
FS = 5.0
CHANNELS = ["X", "Y", "Z", "C3_14_r1", "C3_14_r2", "C3_14_r3"]


@pytest.fixture(scope="module")
def ttl_only():
    """TTL as the only signal, noiseless DWS readout, interpolation order 51 in the instrument
    and in TDI (the two interpolation paths of the TX terms: delayed in the instrument, nested
    in the regressor chains). Measured: constants 3e-12, drifts 5e-9 relative, residual 3e-12
    of the requirement. (An unscaled pseudo-inverse in the rotation average once set a false
    floor of 1e-6 here: it dropped the drift directions, whose variances are ~1e10 smaller.)"""
    cfg = validate_config({"tdi": {"order": 51, "use_ranging_bias": False}, "instrument": {"delay_order": 51},
                           "estimation": {"regressor_order": 51}})  # the algebra to rounding: data's order
    orb = simulate_orbits(DURATION, FS, cfg["orbit"], 1)
    cl = dict(cfg["closed_loop"])
    cl["dws"] = dict(cl["dws"], enabled=False)
    jit = simulate_jitter(orb["psi"], FS, DURATION, "single", False, cl, 1)
    meas = simulate_measurements(orb, jit, {s: {"enabled": False} for s in noise.SOURCES}, cfg["ttl"],
                                 cfg["instrument"], 1)
    td = run_tdi(meas, tdi_delays(orb, meas["time"].values, False), FS, CHANNELS, TdiSettings(order=51, clock_correction="off"))
    return cfg, orb, jit, meas, td


def test_noiseless_ttl_is_recovered_and_subtracted(ttl_only):
    cfg, orb, jit, meas, td = ttl_only
    ds = estimate_variant(ChannelInputs(orb, jit, meas, td),
                          load_catalogue(), "C3_14", "hf", cfg["estimation"], cfg["tdi"])
    rel = np.abs(ds["error"].values) / np.abs(ds["truth"].values)
    const = np.array([p.endswith("constant") for p in ds["param"].values])
    assert rel[const].max() < 1e-10
    # a drift term changes the TTL by only ~6e-4 of its constant over one hour: same absolute
    # floor, larger relative error
    assert rel[~const].max() < 1e-7
    # residual at the numerical floor, orders of magnitude below the requirement and the TTL
    assert ds.attrs["max_residual_ratio"] < 1e-9
    assert np.all(ds["residual_asd"].values < 1e-9 * ds["ttl_asd"].values)
    assert ds.attrs["passes"] == 1


def test_default_regressor_order_costs_far_less_than_the_noise(ttl_only):
    """At estimation.regressor_order's default (21, not the data's 51) the noiseless fit is
    limited by the regressors' interpolation error alone, far below any sensing noise; order 5
    is visibly worse (the test would fail with such a default)."""
    cfg, orb, jit, meas, td = ttl_only
    def worst(order):
        est = dict(cfg["estimation"], regressor_order=order)
        ds = estimate_variant(ChannelInputs(orb, jit, meas, td), load_catalogue(), "C3_14", "hf", est, cfg["tdi"])
        rel = np.abs(ds["error"].values) / np.abs(ds["truth"].values)
        const = np.array([p.endswith("constant") for p in ds["param"].values])
        return rel[const].max(), ds.attrs["max_residual_ratio"]

    default = validate_config({})["estimation"]["regressor_order"]
    rel, ratio = worst(default)
    rel_low, _ = worst(5)
    print(f"order {default}: {rel:.2e} relative, residual {ratio:.2e} of the requirement; order 5: {rel_low:.2e}")
    assert rel < 1e-5 and ratio < 1e-4
    assert rel_low > 10 * rel


def test_dws_noise_biases_the_fit_and_is_reported(ttl_only):
    cfg, orb, _, meas, td = ttl_only
    jit = simulate_jitter(orb["psi"], FS, DURATION, "single", False, cfg["closed_loop"], 1)
    ds = estimate_variant(ChannelInputs(orb, jit, meas, td),
                          load_catalogue(), "C3_14", "hf", cfg["estimation"], cfg["tdi"])
    nsr = ds["dws_noise_to_signal"].values
    assert np.all(nsr > 0) and np.all(np.isfinite(nsr))
    # with real DWS sensing noise the fit is no longer exact
    assert ds.attrs["max_residual_ratio"] > 1e-3
    # the inverse-variance combination is never less precise than the best single rotation
    assert np.all(ds["sigma"].values <= ds["rotation_sigma"].min(dim="rotation").values * (1 + 1e-9))


def test_nan_in_dws_and_bad_band_fail_before_fitting(ttl_only):
    cfg, orb, jit, meas, td = ttl_only
    bad = jit.copy(deep=True)
    bad["dws_phi_measured"][2, 100] = np.nan
    with pytest.raises(ValueError, match="dws_phi_measured.*NaN"):
        estimate_variant(ChannelInputs(orb, bad, meas, td),
                         load_catalogue(), "C3_14", "hf", cfg["estimation"], cfg["tdi"])
    est = dict(cfg["estimation"], bands={"hf": [0.1, 3.0]})
    with pytest.raises(ValueError, match=r"estimation.bands.hf.*fs/2"):
        estimate_variant(ChannelInputs(orb, jit, meas, td), load_catalogue(), "C3_14", "hf", est, cfg["tdi"])
    with pytest.raises(ValueError, match="C9_99"):
        estimate_variant(ChannelInputs(orb, jit, meas, td),
                         load_catalogue(), "C9_99", "hf", cfg["estimation"], cfg["tdi"])


def test_report_parses_names_and_marks_missing_claims(ttl_only):
    cfg, orb, jit, meas, td = ttl_only
    ds = estimate_variant(ChannelInputs(orb, jit, meas, td),
                          load_catalogue(), "C3_14", "hf", cfg["estimation"], cfg["tdi"])
    key = Key.parse("single_off_C3_14_hf", ["C3_14", "C28_16"], ["hf", "lf"])
    assert key == Key("single", "off", "C3_14", "hf", False)
    assert Key.parse("single_off_C3_14_hf_dwsbias", ["C3_14"], ["hf"]).bias
    table = summary_csv({key: ds})
    assert table.splitlines()[0].startswith("mode,modulation,band,channel,condition_number")
    verdicts = [v for _, v, _ in claims({key: ds}, DURATION)]
    assert verdicts.count("NOT EVALUATED") == 7


def test_claims_on_failed_fits_are_unreliable_with_the_reason(ttl_only):
    """Claim 1 reads single_off_C3_12_hf: PASS when its fit is good and below the flat 0.3 pm
    (the noiseless fit is; a C3_14 product stands in for it here), UNRELIABLE naming the failed
    checks when it is not."""
    cfg, orb, jit, meas, td = ttl_only
    ds = estimate_variant(ChannelInputs(orb, jit, meas, td),
                          load_catalogue(), "C3_14", "hf", cfg["estimation"], cfg["tdi"])
    key = Key("single", "off", "C3_12", "hf")
    assert ds.attrs["fit_ok"] == 1 and ds.attrs["failed_checks"] == ""
    text, verdict, evidence = claims({key: ds}, DURATION)[0]
    assert verdict == "PASS" and "flat: " in evidence and "per_link_nsf: " in evidence
    bad = ds.copy()
    bad.attrs = dict(ds.attrs, fit_ok=0, failed_checks="stationarity;subtraction_gain")
    text, verdict, evidence = claims({key: bad}, DURATION)[0]
    assert verdict == "UNRELIABLE"
    assert "single_off_C3_12_hf: stationarity, subtraction_gain" in evidence
    row = summary_csv({key: bad}).splitlines()
    assert "fit_ok" in row[0] and "max_residual_ratio_flat" in row[0] and ",false,stationarity;subtraction_gain," in row[1]


def test_both_bands_from_one_job_equal_separate_estimates(ttl_only):
    """estimate_channel shares regressors and band-independent products between the bands."""
    cfg, orb, _, meas, td = ttl_only
    jit = simulate_jitter(orb["psi"], FS, DURATION, "single", False, cfg["closed_loop"], 1)
    both = estimate_channel(ChannelInputs(orb, jit, meas, td),
                            load_catalogue(), "C3_14", ["hf", "lf"], cfg["estimation"],
                            cfg["tdi"])
    for band in ("hf", "lf"):
        one = estimate_variant(ChannelInputs(orb, jit, meas, td),
                               load_catalogue(), "C3_14", band, cfg["estimation"], cfg["tdi"])
        # NaN-aware: chi2 is not applicable (NaN) without instrument noise
        assert set(both[band].attrs) == set(one.attrs)
        for key, value in one.attrs.items():
            np.testing.assert_equal(both[band].attrs[key], value, err_msg=key)
        for var in one.data_vars:
            np.testing.assert_array_equal(both[band][var].values, one[var].values, err_msg=f"{band} {var}")


def test_corrected_and_iv_estimators_reduce_the_errors_in_variables_bias(ttl_only):
    """End to end with DWS sensing noise in the loop: plain LS shrinks the constants (measured
    0.6 at 1-2 h); bias-corrected LS (noise-only loop simulation) and IV (redundant DWS
    readout) bring the projection on the truth much closer to 1."""
    cfg, orb, _, meas, td = ttl_only
    jit = simulate_jitter(orb["psi"], FS, DURATION, "single", False, cfg["closed_loop"], 1)
    est_cfg = dict(cfg["estimation"], estimators=["ls", "corrected", "iv"])
    sim = noise_only_jitter(orb["psi"], FS, DURATION, "single", cfg["closed_loop"], 1)
    ds = estimate_channel(ChannelInputs(orb, jit, meas, td, noise_only=sim), load_catalogue(), "C3_14", ["hf"],
                          est_cfg, cfg["tdi"])["hf"]
    assert list(ds["estimator"].values) == ["ls", "corrected", "iv"] and ds.attrs["estimators_not_applicable"] == ""
    const = np.array([p.endswith("constant") for p in ds["param"].values])
    t = ds["truth"].values[const]
    shrink = {m: float(ds["method_estimate"].sel(estimator=m, combination="ivw").values[const] @ t / (t @ t))
              for m in ("ls", "corrected", "iv")}
    print(shrink)
    assert shrink["ls"] < 0.8
    assert shrink["corrected"] > shrink["ls"] + 0.1 and shrink["iv"] > shrink["ls"] + 0.1
    # the primary estimate is LS, IVW
    np.testing.assert_array_equal(ds["estimate"].values, ds["method_estimate"].sel(estimator="ls", combination="ivw").values)
    assert np.all(np.abs(ds["rx_tx_correlation"].values) <= 1) and ds["regressor_noise_to_signal"].shape == (3, 48)


def test_channel_links_of_catalogue_names_and_search_channels():
    from tqpipe.study.keys import channel_links
    from tqpipe.stages import channel_metadata

    assert channel_links("C28_16") == 16 and channel_links("C3_14") == 14 and channel_links("X") is None
    # a search-found channel: the catalogue's link count, carried by the estimate product
    shipped = "tdi_search_16"  # the packaged catalogue, by the name config/config.yaml gives it
    meta = channel_metadata("S16a", [shipped])
    assert meta == {"channel_paths": "121 -13 32 -21 13 -321 131 -12 23 -31 12 -231", "channel_links": 16}
    assert channel_links("S16a", meta) == 16 and channel_links("S16a") is None
    assert channel_links("Z16a", {"channel_links": 12}) == 12
    assert channel_metadata("C3_14", [shipped]) == {}


def test_sensitivity_table_claims_and_figure_from_estimates(ttl_only, tmp_path):
    """The sensitivity summary keys rows by point, says where a claim holds, and plots."""
    from tqpipe.study import sensitivity
    from tqpipe.study.sweep import Point

    cfg, orb, jit, meas, td = ttl_only
    ds = estimate_variant(ChannelInputs(orb, jit, meas, td),
                          load_catalogue(), "C3_14", "hf", cfg["estimation"], cfg["tdi"])
    worse = ds.copy()
    worse.attrs = dict(ds.attrs, max_residual_ratio=3.0, passes=0, max_residual_ratio_flat=3.0, passes_flat=0)
    key = Key("symmetric", "off", "C3_14", "hf")
    pts = {"dws_noise=x0.1": Point("dws_noise=x0.1", "dws_noise", 1e-9, 0.1, (("closed_loop.dws.asd", 1e-9),))}
    est = {"base": {key: worse}, "dws_noise=x0.1": {key: ds}}
    table = sensitivity.sensitivity_csv(est, pts).splitlines()
    assert table[0].startswith("point,parameter,value,factor,mode") and "ls_ivw_max_residual_ratio" in table[0]
    assert table[1].startswith("base,,,1,symmetric,off,C3_14,hf,3,false")
    assert table[2].startswith("dws_noise=x0.1,dws_noise,1e-09,0.1,symmetric,off,C3_14,hf")
    md = sensitivity.sensitivity_markdown(est, pts, {"base": DURATION, "dws_noise=x0.1": DURATION})
    # claim 4 needs C3_12 too: not evaluated; the table lists both points
    assert "| `dws_noise=x0.1` |" in md and "NOT EVALUATED" in md
    series = sensitivity.claim_variant_series(est, pts)
    assert series["claim 4: symmetric off C3_14 hf"]["dws_noise"] == [(0.1, ds.attrs["max_residual_ratio_flat"]), (1.0, 3.0)]
    sensitivity.plot_sensitivity(series, tmp_path / "s.png")
    assert (tmp_path / "s.png").stat().st_size > 1000


def test_lf_fit_on_the_reduced_chain_does_not_ring():
    """The reduced chain (2 h, single/off, C3_14, every noise of the paper, seed of the config):
    the lf (0.01-0.1 Hz) fit leaves at most 60x the requirement in X and passes its
    stationarity check. Before the anti-aliasing stage and the settled band-pass edge the
    same chain gave 6.9e3x (coefficient error 74 mm/rad): the laser interpolation residual
    near Nyquist rang through a fixed 300 s edge into the fit."""
    cfg = validate_config({"duration": 7200.0})
    seed = cfg["seed"]
    orb = simulate_orbits(7200.0, FS, cfg["orbit"], seed)
    jit = simulate_jitter(orb["psi"], FS, 7200.0, "single", False, cfg["closed_loop"], seed)
    meas = simulate_measurements(orb, jit, cfg["noise"], cfg["ttl"], cfg["instrument"], seed)
    channels = ["X", "Y", "Z", "C3_14_r1", "C3_14_r2", "C3_14_r3"]
    td = run_tdi(meas, tdi_delays(orb, meas["time"].values, True), FS, channels,
                 TdiSettings(order=cfg["tdi"]["order"], clock_correction="on", reduce_modulation=True))
    sim = noise_only_jitter(orb["psi"], FS, 7200.0, "single", cfg["closed_loop"], seed)
    ds = estimate_channel(ChannelInputs(orb, jit, meas, td, noise_only=sim), load_catalogue(), "C3_14", ["lf"],
                          cfg["estimation"], cfg["tdi"])["lf"]
    a = ds.attrs
    print({k: a[k] for k in ("max_residual_ratio", "max_residual_ratio_flat", "coefficient_rms_error", "edge",
                             "check_stationarity", "check_chi2", "failed_checks")})
    assert a["max_residual_ratio"] <= 60
    assert a["check_stationarity"] < cfg["estimation"]["self_checks"]["stationarity_max"]
    assert 900 < a["edge"] < 1200


@pytest.fixture(scope="module")
def with_dws_noise(ttl_only):
    """The TTL-only chain with DWS sensing noise in the loop and its noise-only simulation."""
    cfg, orb, _, meas, td = ttl_only
    jit = simulate_jitter(orb["psi"], FS, DURATION, "single", False, cfg["closed_loop"], 1)
    sim = noise_only_jitter(orb["psi"], FS, DURATION, "single", cfg["closed_loop"], 1)
    return cfg, ChannelInputs(orb, jit, meas, td, noise_only=sim)


def test_fd_is_fitted_once_stored_in_every_band_and_can_drive_the_subtraction(with_dws_noise):
    """fd: one joint fit over the raw rotations in estimation.fd.band, the same numbers in the hf
    and lf products under both combination labels, its Fisher covariance stored; with
    subtract_with = fd it is the headline estimate; its EIV correction undoes most of the LS
    shrinkage of the constants."""
    cfg, inputs = with_dws_noise
    est_cfg = dict(cfg["estimation"], estimators=["ls", "fd"], subtract_with="fd")
    out = estimate_channel(inputs, load_catalogue(), "C3_14", ["hf", "lf"], est_cfg, cfg["tdi"])
    hf, lf = out["hf"], out["lf"]
    assert list(hf["estimator"].values) == ["ls", "fd"] and hf.attrs["estimator"] == "fd"
    fd = hf["method_estimate"].sel(estimator="fd")
    np.testing.assert_array_equal(fd.sel(combination="ivw").values, fd.sel(combination="joint").values)
    np.testing.assert_array_equal(fd.values, lf["method_estimate"].sel(estimator="fd").values)
    np.testing.assert_array_equal(hf["method_sigma"].sel(estimator="fd").values,
                                  lf["method_sigma"].sel(estimator="fd").values)
    assert not np.array_equal(hf["method_estimate"].sel(estimator="ls").values,
                              lf["method_estimate"].sel(estimator="ls").values)
    np.testing.assert_array_equal(hf["estimate"].values, fd.sel(combination="joint").values)
    np.testing.assert_array_equal(hf["sigma"].values, hf["method_sigma"].sel(estimator="fd", combination="joint").values)
    cov = hf["fd_fisher_covariance"].values
    assert cov.shape == (48, 48) and np.allclose(cov, cov.T) and np.all(np.diag(cov) > 0)
    a = hf.attrs
    # the lower edge follows the record: 10 cycles of the hour, not the configured 1 mHz
    fd_cfg = cfg["estimation"]["fd"]
    assert (a["fd_band_low"], a["fd_band_high"]) == (fd_cfg["min_cycles"] / DURATION, fd_cfg["band"][1])
    assert a["fd_band_low"] > fd_cfg["band"][0]
    assert a["fd_eiv_corrected"] == 1 and a["fd_iterations"] == 3 and a["fd_n_channels"] == 3 and a["fd_n_bins"] > 1000
    for band in (hf, lf):  # self-checks of the subtracting fd estimate, per band
        assert np.isfinite(band.attrs["check_stationarity"]) and band.attrs["check_condition"] > 1
        assert np.isfinite(band["method_max_residual_ratio_flat"].sel(estimator="fd").values).all()
    # per-rotation fd fits (each rotation alone) are never more precise than the joint fit
    assert np.all(hf["sigma"].values <= hf["rotation_sigma"].min(dim="rotation").values * 1.05)
    const = np.array([p.endswith("constant") for p in hf["param"].values])
    t = hf["truth"].values[const]
    shrink = {m: float(hf["method_estimate"].sel(estimator=m, combination="ivw").values[const] @ t / (t @ t))
              for m in ("ls", "fd")}
    print(shrink, {k: a[k] for k in ("fd_condition_number", "max_residual_ratio_flat", "failed_checks")})
    assert shrink["fd"] > shrink["ls"] + 0.1
    assert abs(shrink["fd"] - 1) < 0.05  # measured 0.99998 (plain fd 0.844, corrected LS 0.953)


def test_subtract_with_must_be_a_configured_estimator(with_dws_noise):
    cfg, inputs = with_dws_noise
    est_cfg = dict(cfg["estimation"], estimators=["ls"], subtract_with="fd")
    with pytest.raises(ValueError, match=r"estimation.subtract_with: 'fd' is not among estimation.estimators \['ls'\]"):
        estimate_channel(inputs, load_catalogue(), "C3_14", ["hf"], est_cfg, cfg["tdi"])
    bad_band = dict(cfg["estimation"], estimators=["fd"], fd=dict(cfg["estimation"]["fd"], band=[1e-3, 3.0]))
    with pytest.raises(ValueError, match=r"estimation.fd.band.*fs/2"):
        estimate_channel(inputs, load_catalogue(), "C3_14", ["hf"], bad_band, cfg["tdi"])


def test_fd_joint_channels_fit_other_families_with_the_own_rotations(with_dws_noise):
    """estimation.fd.joint_channels adds the rotations of other families to fd's joint fit
    (here C3_12 with C3_14: six channels); they must be in the TDI file."""
    cfg, inputs = with_dws_noise
    est_cfg = dict(cfg["estimation"], estimators=["ls", "fd"],
                   fd=dict(cfg["estimation"]["fd"], joint_channels=["C3_12", "C3_14"], eiv_correction=False))
    with pytest.raises(ValueError, match=r"TDI file lacks channels \['C3_12_r1', 'C3_12_r2', 'C3_12_r3'\]"):
        estimate_channel(inputs, load_catalogue(), "C3_14", ["hf"], est_cfg, cfg["tdi"])
    more = run_tdi(inputs.measurements, tdi_delays(inputs.orbits, inputs.measurements["time"].values, False), FS,
                   CHANNELS + ["C3_12_r1", "C3_12_r2", "C3_12_r3"], TdiSettings(order=51, clock_correction="off"))
    six = estimate_channel(ChannelInputs(inputs.orbits, inputs.jitter, inputs.measurements, more), load_catalogue(),
                           "C3_14", ["hf"], est_cfg, cfg["tdi"])["hf"]
    own = estimate_channel(ChannelInputs(inputs.orbits, inputs.jitter, inputs.measurements, more), load_catalogue(),
                           "C3_14", ["hf"], dict(est_cfg, fd=dict(est_cfg["fd"], joint_channels=[])),
                           cfg["tdi"])["hf"]
    assert six.attrs["fd_n_channels"] == 6 and own.attrs["fd_n_channels"] == 3 and six.attrs["fd_eiv_corrected"] == 0
    assert list(six["rotation"].values) == ["C3_14_r1", "C3_14_r2", "C3_14_r3"]
    s6 = six["method_sigma"].sel(estimator="fd", combination="joint").values
    s3 = own["method_sigma"].sel(estimator="fd", combination="joint").values
    print(f"fd sigma, 6 channels / 3: median {np.median(s6 / s3):.3f}")
    assert np.all(s6 <= s3 * 1.05) and np.median(s6 / s3) < 0.99
    # the LS estimates do not see the other family
    np.testing.assert_array_equal(six["method_estimate"].sel(estimator="ls").values,
                                  own["method_estimate"].sel(estimator="ls").values)


def test_cramer_rao_bound_of_each_band_and_of_fd_in_the_products(with_dws_noise):
    """The bound block: fd's whole-band bound and each fit band's (fd's Fisher matrix on that
    band's bins). Less data carries less information, so the band-limited error term lies above
    the whole-band one at every frequency (same Welch cross-spectra: an exact inequality); every
    bound lies above its sensing-noise floor; the data lengths that meet the requirement follow
    from the stored spectra and agree with the ratios."""
    from tqpipe.study.feasibility import feasibility_rows, product_days
    from tqpipe.study.keys import Key

    cfg, inputs = with_dws_noise
    est_cfg = dict(cfg["estimation"], estimators=["ls", "fd"])
    out = estimate_channel(inputs, load_catalogue(), "C3_14", ["hf", "lf"], est_cfg, cfg["tdi"])
    for name, ds in out.items():
        assert list(ds["bound"].values) == ["band", "fd"]
        err = ds["bound_error_asd"]
        assert np.all(err.sel(bound="band").values >= err.sel(bound="fd").values * (1 - 1e-9)), name
        assert np.all(ds["bound_residual_asd"].values >= ds["bound_floor_asd"].values[None, :])
        assert float(ds["bound_band_low"].sel(bound="band")) == est_cfg["bands"][name][0]
        for b in ("band", "fd"):
            for ch in ("X", "Y", "Z"):  # the bound covers every Michelson channel, each on its own curve
                sel = ds.sel(bound=b, channel=ch)
                for flat, suffix in ((True, "_flat"), (False, "")):
                    days = product_days(ds, b, ch, flat=flat)
                    ratio = float(sel["bound_residual_ratio" + suffix])
                    assert (days <= float(sel["bound_duration"]) / 86400 * (1 + 1e-9)) == (ratio <= 1.0), \
                        (name, b, ch, days, ratio)
                    assert float(sel["floor_ratio" + suffix]) <= ratio
        # the error term tabulated over the sensing noise is the stored one at the simulated noise,
        # and moves with it: the measured regressors' sensing noise counts in the Fisher matrix
        scaled = ds["bound_error_scaled_asd"]
        one = int(np.argmin(np.abs(np.log(ds["sensing_scale"].values))))
        assert ds["sensing_scale"].values[one] == pytest.approx(1.0, rel=1e-12)
        np.testing.assert_allclose(scaled.isel(sensing_scale=one).values, err.values, rtol=1e-6)
        assert not np.allclose(scaled.isel(sensing_scale=0).values, err.values, rtol=1e-2, atol=0.0)
    # the band-limited hf bound is far above the whole band's where the hf band has no data
    low = out["hf"]["frequency"].values < 0.05
    hf_err = out["hf"]["bound_error_asd"]
    assert np.median(hf_err.sel(bound="band").values[..., low] / hf_err.sel(bound="fd").values[..., low]) > 1.5
    rows = feasibility_rows({Key("single", "off", "C3_14", b, False): ds for b, ds in out.items()})
    # fd's bound listed once; every bound in X, Y, Z and their worst, which names its channel
    assert [(r["band"], r["channel"]) for r in rows] == [(b, c) for b in ("fd", "hf", "lf") for c in ("X", "Y", "Z", "worst")]
    for worst in (r for r in rows if r["channel"] == "worst"):
        same = [r for r in rows if r["band"] == worst["band"] and r["channel"] == worst["limiting_channel"]]
        assert same and same[0]["bound_residual_ratio_flat"] == worst["bound_residual_ratio_flat"]
    print({r["band"]: (r["bound_residual_ratio_flat"], r["floor_ratio_flat"], r["achieved_residual_ratio_flat"])
           for r in rows})


@pytest.mark.parametrize("combination", ["ivw", "joint"])
def test_multivariate_eiv_prediction_matches_the_observed_ls_projection(with_dws_noise, combination):
    """End to end, 1 h with DWS sensing noise in the loop: (Σ_x + Σ_n)⁻¹Σ_x θ from the true-angle
    regressors and the noise-only realisation's sensing noise, combined like the estimate,
    predicts the observed projection of the LS estimate on the truth; the one-parameter
    1/(1 + r) does not. Without the noise-only product the prediction is NaN with the reason."""
    cfg, inputs = with_dws_noise
    est_cfg = dict(cfg["estimation"], estimators=["ls"], combination=combination)
    ds = estimate_variant(inputs, load_catalogue(), "C3_14", "hf", est_cfg, cfg["tdi"])
    a = ds.attrs
    print(combination, a["predicted_projection"], a["observed_projection"], a["expected_attenuation_median"])
    assert a["observed_projection"] == a["observed_attenuation"] and a["predicted_projection_note"] == ""
    # measured: predicted 0.746 / 0.770 against observed 0.718 / 0.742 (ivw / joint), scalar 0.828
    # (6 h: 0.626 against 0.627, scalar 0.832)
    miss = abs(a["predicted_projection"] - a["observed_projection"])
    assert miss < 0.05
    assert abs(a["expected_attenuation_median"] - a["observed_projection"]) > max(0.08, 2 * miss)
    assert ds["eiv_predicted_estimate"].shape == (48,)
    bare = ChannelInputs(inputs.orbits, inputs.jitter, inputs.measurements, inputs.tdi)
    none = estimate_variant(bare, load_catalogue(), "C3_14", "hf", est_cfg, cfg["tdi"])
    assert np.isnan(none.attrs["predicted_projection"]) and "noise-only" in none.attrs["predicted_projection_note"]
    assert "eiv_predicted_estimate" not in none
    np.testing.assert_array_equal(none["estimate"].values, ds["estimate"].values)  # the fit does not change


def test_a_glitch_in_a_tdi_input_fails_the_fit_and_names_where(with_dws_noise):
    """50 samples of one rotation multiplied by 1000 (a 10 s glitch): the glitch check fails the
    fit, names the rotation and the time; the same data without it pass the check."""
    cfg, inputs = with_dws_noise
    clean = estimate_variant(inputs, load_catalogue(), "C3_14", "hf", cfg["estimation"], cfg["tdi"])
    assert clean.attrs["check_glitch"] < 10 and "glitch" not in clean.attrs["failed_checks"]
    td = inputs.tdi.copy(deep=True)
    k = int(np.searchsorted(td["time"].values, 1800.0))
    td["tdi"].loc[{"channel": "C3_14_r2"}][k:k + 50] *= 1000.0
    assert np.abs(td["tdi"].sel(channel="C3_14_r2").values - inputs.tdi["tdi"].sel(channel="C3_14_r2").values).max() > 0
    glitched = estimate_variant(ChannelInputs(inputs.orbits, inputs.jitter, inputs.measurements, td,
                                              noise_only=inputs.noise_only),
                                load_catalogue(), "C3_14", "hf", cfg["estimation"], cfg["tdi"])
    assert glitched.attrs["check_glitch"] > 1e4 and glitched.attrs["fit_ok"] == 0
    assert "glitch" in glitched.attrs["failed_checks"].split(";")
    worst = glitched.attrs["glitch_worst"]
    assert worst.startswith("C3_14_r2 at t = ") and abs(float(worst.split("= ")[1][:-2]) - 1800.0) < 20.0


@pytest.fixture(scope="module")
def with_instrument_noise(with_dws_noise):
    """The DWS-noise chain with every instrument noise source on: measurements whose gaps and
    glitches the estimate must handle."""
    cfg, inputs = with_dws_noise
    meas = simulate_measurements(inputs.orbits, inputs.jitter, cfg["noise"], cfg["ttl"], cfg["instrument"], 1)
    return cfg, inputs, meas


def _defect_chain(cfg, inputs, meas, glitches=(), gaps=()):
    """Defects injected as the measurement stage does, then TDI and the hf estimate of C3_14 (ls)."""
    meas = apply_defects(meas, list(glitches), list(gaps))
    td = run_tdi(meas, tdi_delays(inputs.orbits, meas["time"].values, False), FS, CHANNELS,
                 TdiSettings.from_config(cfg["tdi"]))
    est_cfg = dict(cfg["estimation"], estimators=["ls"])
    est = estimate_variant(ChannelInputs(inputs.orbits, inputs.jitter, meas, td, noise_only=inputs.noise_only),
                           load_catalogue(), "C3_14", "hf", est_cfg, cfg["tdi"])
    return meas, td, est


@pytest.fixture(scope="module")
def clean_chain(with_instrument_noise):
    """(measurements, TDI, hf estimate) of the instrument-noise chain without defects."""
    cfg, inputs, meas = with_instrument_noise
    return _defect_chain(cfg, inputs, meas)


def test_a_ten_percent_gap_is_masked_and_the_estimate_stays_within_two_sigma(with_instrument_noise, clean_chain):
    cfg, inputs, meas = with_instrument_noise
    whole = clean_chain[2]
    gapped_meas, td, gapped = _defect_chain(cfg, inputs, meas, gaps=[{"start": 1500.0, "length": 360.0}])
    assert int((gapped_meas["valid"] == 0).sum()) == 360 * FS
    assert float(np.abs(gapped_meas["isi_carrier"].values[:, gapped_meas["valid"].values == 0]).max()) == 0.0
    # TDI widens the gap by each channel's delays and stencil and is zero there
    lost = int((td["valid"] == 0).sum())
    assert 360 * FS < lost < 360 * FS + 2 * td.attrs["gap_reach_samples"] + 1
    assert float(np.abs(td["tdi"].values[:, td["valid"].values == 0]).max()) == 0.0
    a = gapped.attrs
    assert 0.1 < a["gap_masked_fraction"] < 0.2 and 1.05 < a["gap_sigma_factor"] < 1.15
    assert whole.attrs["gap_masked_fraction"] == 0.0 and whole.attrs["gap_sigma_factor"] == 1.0
    # the masked fit agrees with the fit of the whole record within the σ the gap leaves
    pull = (gapped["estimate"].values - whole["estimate"].values) / gapped["sigma"].values
    assert np.sqrt(np.mean(pull**2)) < 2.0
    assert np.all(gapped["sigma"].values > whole["sigma"].values)
    # the ASDs of X, Y, Z see the data that exist: after the subtraction as in the whole record
    ratio = gapped["after_asd"].values / whole["after_asd"].values
    assert 0.7 < np.median(ratio) < 1.4 and ratio.max() < 3.0
    assert gapped.attrs["fit_ok"] == whole.attrs["fit_ok"]


def test_a_glitch_of_the_config_fails_the_fit_and_names_where(with_instrument_noise, clean_chain):
    """A 10 nm, 10 s readout glitch on MOSA 12 (instrument.glitches); the same data without it pass."""
    cfg, inputs, meas = with_instrument_noise
    bound = cfg["estimation"]["self_checks"]["glitch_max"]
    glitch = {"time": 1800.0, "mosa": "12", "amplitude": 1e-8, "duration": 10.0}
    glitched_meas, _, est = _defect_chain(cfg, inputs, meas, glitches=[glitch])
    added = glitched_meas["isi_carrier"].sel(mosa="12").values - meas["isi_carrier"].sel(mosa="12").values
    assert np.max(added) == pytest.approx(1e-8, rel=1e-3) and np.count_nonzero(added) == 10 * FS - 1
    np.testing.assert_array_equal(glitched_meas["isi_carrier"].sel(mosa="21").values,
                                  meas["isi_carrier"].sel(mosa="21").values)
    assert est.attrs["check_glitch"] > bound and est.attrs["fit_ok"] == 0
    assert "glitch" in est.attrs["failed_checks"].split(";")
    at = float(est.attrs["glitch_worst"].split("= ")[1][:-2])
    assert 1790.0 < at < 1830.0
    assert clean_chain[2].attrs["check_glitch"] < bound


def test_averaged_readouts_and_the_wiener_subtraction(with_instrument_noise, clean_chain):
    """estimation.dws_readouts: average lowers the sensing-noise floor by √2; estimation.subtraction:
    wiener removes less where the injected noise exceeds the TTL, and is reported beside the direct one."""
    cfg, inputs, _ = with_instrument_noise
    meas, td, direct_only = clean_chain
    out = {}
    for readouts in ("primary", "average"):
        est_cfg = dict(cfg["estimation"], estimators=["ls", "fd"], subtraction="wiener", dws_readouts=readouts)
        out[readouts] = estimate_variant(ChannelInputs(inputs.orbits, inputs.jitter, meas, td,
                                                       noise_only=inputs.noise_only),
                                         load_catalogue(), "C3_14", "hf", est_cfg, cfg["tdi"])
    f = out["primary"]["frequency"].values
    band = (f > 0.1) & (f < 1.0)
    floor = out["average"]["bound_floor_asd"].values / out["primary"]["bound_floor_asd"].values
    np.testing.assert_allclose(np.median(floor[:, band], axis=1), 1 / np.sqrt(2), rtol=0.1)
    for ds in out.values():
        direct, optimal = ds["residual_asd"].values, ds["residual_asd_wiener"].values
        assert np.all(optimal[:, band] <= 1.02 * direct[:, band])  # h ≤ 1: never more of the injected noise
        top = f > 0.5  # the injected noise above the TTL: the Wiener residual is clearly lower there
        assert np.all(optimal[:, top].mean(axis=1) < 0.8 * direct[:, top].mean(axis=1))
        gain = ds["wiener_gain"].values
        assert np.all((gain >= 0) & (gain <= 1)) and np.all(gain[:, f < 0.05] > 0.99)
        assert ds.attrs["subtraction"] == "wiener" and ds.attrs["max_residual_ratio_flat_wiener"] > 0
    # the direct subtraction's product is that of a run without the option
    assert "residual_asd_wiener" not in direct_only and "subtraction" not in direct_only.attrs
