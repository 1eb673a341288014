"""End-to-end estimation physics: the chain orbits -> jitter -> measurements -> TDI -> fit."""

import numpy as np
import pytest

from tqpipe import noise
from tqpipe.analysis import estimate_variant
from tqpipe.closedloop import simulate_jitter
from tqpipe.config import validate_config
from tqpipe.instrument import simulate_measurements
from tqpipe.orbits import simulate_orbits
from tqpipe.report import Key, claims, summary_csv
from tqpipe.orbits import tdi_delays
from tqpipe.tdi import load_catalogue, run_tdi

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
    cfg = validate_config({"tdi": {"order": 51, "use_ranging_bias": False}, "instrument": {"delay_order": 51}})
    orb = simulate_orbits(DURATION, FS, cfg["orbit"], 1)
    cl = dict(cfg["closed_loop"])
    cl["dws"] = dict(cl["dws"], enabled=False)
    jit = simulate_jitter(orb["psi"], FS, DURATION, "single", False, cl, 1)
    meas = simulate_measurements(orb, jit, {s: {"enabled": False} for s in noise.SOURCES}, cfg["ttl"],
                                 cfg["instrument"], 1)
    td = run_tdi(meas, tdi_delays(orb, meas["time"].values, False), FS, CHANNELS, 51, clock_correction_mode="off")
    return cfg, orb, jit, meas, td


def test_noiseless_ttl_is_recovered_and_subtracted(ttl_only):
    cfg, orb, jit, meas, td = ttl_only
    ds = estimate_variant(orb, jit, meas, td, load_catalogue(), "C3_14", "hf", cfg["estimation"], cfg["tdi"], 1)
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


def test_dws_noise_biases_the_fit_and_is_reported(ttl_only):
    cfg, orb, _, meas, td = ttl_only
    jit = simulate_jitter(orb["psi"], FS, DURATION, "single", False, cfg["closed_loop"], 1)
    ds = estimate_variant(orb, jit, meas, td, load_catalogue(), "C3_14", "hf", cfg["estimation"], cfg["tdi"], 1)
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
        estimate_variant(orb, bad, meas, td, load_catalogue(), "C3_14", "hf", cfg["estimation"], cfg["tdi"], 1)
    est = dict(cfg["estimation"], bands={"hf": [0.1, 3.0]})
    with pytest.raises(ValueError, match=r"estimation.bands.hf.*fs/2"):
        estimate_variant(orb, jit, meas, td, load_catalogue(), "C3_14", "hf", est, cfg["tdi"], 1)
    with pytest.raises(ValueError, match="C9_99"):
        estimate_variant(orb, jit, meas, td, load_catalogue(), "C9_99", "hf", cfg["estimation"], cfg["tdi"], 1)


def test_report_parses_names_and_marks_missing_claims(ttl_only):
    cfg, orb, jit, meas, td = ttl_only
    ds = estimate_variant(orb, jit, meas, td, load_catalogue(), "C3_14", "hf", cfg["estimation"], cfg["tdi"], 1)
    key = Key.parse("single_off_C3_14_hf", ["C3_14", "C28_16"], ["hf", "lf"])
    assert key == Key("single", "off", "C3_14", "hf", False)
    assert Key.parse("single_off_C3_14_hf_dwsbias", ["C3_14"], ["hf"]).bias
    table = summary_csv({key: ds})
    assert table.splitlines()[0].startswith("mode,modulation,band,channel,condition_number")
    verdicts = [v for _, v, _ in claims({key: ds}, DURATION)]
    assert verdicts.count("NOT EVALUATED") == 7


def test_both_bands_from_one_job_equal_separate_estimates(ttl_only):
    """estimate_channel shares regressors and band-independent products between the bands."""
    from tqpipe.analysis import estimate_channel

    cfg, orb, _, meas, td = ttl_only
    jit = simulate_jitter(orb["psi"], FS, DURATION, "single", False, cfg["closed_loop"], 1)
    both = estimate_channel(orb, jit, meas, td, load_catalogue(), "C3_14", ["hf", "lf"], cfg["estimation"],
                            cfg["tdi"], 1)
    for band in ("hf", "lf"):
        one = estimate_variant(orb, jit, meas, td, load_catalogue(), "C3_14", band, cfg["estimation"], cfg["tdi"], 1)
        assert both[band].attrs == one.attrs
        for var in one.data_vars:
            np.testing.assert_array_equal(both[band][var].values, one[var].values, err_msg=f"{band} {var}")
