"""Second-order TTL: injection in the measurements, the quadratic estimation model, the DC-bias
shift of the linear constants, defaults unchanged, config errors."""

import numpy as np
import pytest

from tqpipe import estimation, labels

from tqpipe.physics import noise, quadratic
from tqpipe.study.channel import ChannelInputs, estimate_variant
from tqpipe.dag.validate import check_config
from tqpipe.physics.closedloop import simulate_jitter
from tqpipe.config import ConfigError, validate_config
from tqpipe.physics.instrument import simulate_measurements, ttl_coefficients
from tqpipe.physics.orbits import simulate_orbits, tdi_delays
from tqpipe.tdi import TdiSettings, load_catalogue, run_tdi

DURATION = 3600.0
FS = 5.0
CHANNELS = ["X", "Y", "Z", "C3_14_r1", "C3_14_r2", "C3_14_r3"]
QUAD_ON = {"enabled": True, "magnitude": 0.1}
#: DC bias of the measured angles over the true ones (rad), the claim-7 default
BIAS = 1.0e-6
NOISE_OFF = {s: {"enabled": False} for s in noise.SOURCES}


def _config(quad=None, **est):
    ttl = {} if quad is None else {"quadratic": quad}
    est = {"regressor_order": 51, **est}  # the algebra to rounding: the regressors at the data's order
    return validate_config({"tdi": {"order": 51, "use_ranging_bias": False}, "instrument": {"delay_order": 51},
                            "ttl": ttl, "estimation": est})


@pytest.fixture(scope="module")
def chain():
    """Noiseless chain (all instrument noise off, DWS readout exact), as in test_analysis:
    orbits and jitter once; measurements + TDI per TTL setting."""
    cfg = _config()
    orb = simulate_orbits(DURATION, FS, cfg["orbit"], 1)
    cl = dict(cfg["closed_loop"])
    cl["dws"] = dict(cl["dws"], enabled=False)
    jit = simulate_jitter(orb["psi"], FS, DURATION, "single", False, cl, 1)
    cache = {}

    def run(quad, jitter=jit, tag=None):
        key = (tag, None if quad is None else tuple(sorted(quad.items())))
        if key not in cache:
            c = _config(quad)
            meas = simulate_measurements(orb, jitter, NOISE_OFF, c["ttl"], c["instrument"], 1)
            td = run_tdi(meas, tdi_delays(orb, meas["time"].values, False), FS, CHANNELS,
                         TdiSettings(order=51, clock_correction="off"))
            cache[key] = (meas, td)
        return cache[key]

    return cfg, orb, jit, run


def _estimate(chain, quad, model, jitter=None, tag=None, dws_bias=0.0):
    cfg, orb, jit, run = chain
    jitter = jit if jitter is None else jitter
    meas, td = run(quad, jitter, tag)
    est = dict(cfg["estimation"], model=model)
    return estimate_variant(ChannelInputs(orb, jitter, meas, td), load_catalogue(), "C3_14", "hf", est,
                            cfg["tdi"], dws_bias)


def _kind(ds, suffix):
    return np.array([str(p).endswith(suffix) for p in ds["param"].values])


# (a) noiseless recovery --------------------------------------------------------------------

def test_linear_model_recovers_linear_truth_without_quadratic_ttl(chain):
    ds = _estimate(chain, None, "linear")
    assert ds.sizes["param"] == 48 and "estimation_model" not in ds.attrs
    rel = np.abs(ds["error"].values) / np.abs(ds["truth"].values)
    assert rel[_kind(ds, "constant")].max() < 1e-10
    assert rel[_kind(ds, "drift")].max() < 1e-7


def test_quadratic_model_recovers_linear_and_quadratic_truth(chain):
    """84 parameters; measured: constants 6e-12, drifts 8e-9, quadratic 7e-6 relative."""
    ds = _estimate(chain, QUAD_ON, "quadratic")
    meas, _ = chain[3](QUAD_ON)
    assert list(ds["param"].values) == estimation.parameter_names("quadratic")
    assert ds.sizes["param"] == 84 and ds.attrs["estimation_model"] == "quadratic"
    quad = _kind(ds, "quadratic")
    assert quad.sum() == 36
    expect = meas["ttl_quadratic_coefficients"].sel(mosa=list(labels.MOSAS)).values.reshape(-1)
    np.testing.assert_array_equal(ds["truth"].values[quad], expect)
    rel = np.abs(ds["error"].values) / np.abs(ds["truth"].values)
    assert rel[_kind(ds, "constant")].max() < 1e-9
    assert rel[_kind(ds, "drift")].max() < 1e-6
    assert rel[quad].max() < 1e-4
    assert ds.attrs["max_residual_ratio"] < 1e-9
    # RX/TX pairs of the quadratic terms are reported too (24 linear + 18 quadratic)
    assert ds.sizes["pair"] == 42


def test_quadratic_model_finds_no_quadratic_ttl_where_there_is_none(chain):
    ds = _estimate(chain, None, "quadratic")
    quad = _kind(ds, "quadratic")
    assert np.all(ds["truth"].values[quad] == 0.0)
    # against the injected scale: 0.1 m/rad^2 is recovered to ~1e-6 absolute
    assert np.abs(ds["estimate"].values[quad]).max() < 1e-5 * QUAD_ON["magnitude"]
    const = _kind(ds, "constant")
    rel = np.abs(ds["error"].values[const]) / np.abs(ds["truth"].values[const])
    assert rel.max() < 1e-9


def test_unmodelled_quadratic_ttl_biases_the_linear_model(chain):
    """The linear model cannot absorb the second-order TTL: the fit is no longer exact."""
    ds = _estimate(chain, QUAD_ON, "linear")
    rel = np.abs(ds["error"].values) / np.abs(ds["truth"].values)
    assert rel[_kind(ds, "constant")].max() > 1e-8
    assert ds.attrs["max_residual_ratio"] > 1e-7


# (b) DC bias -> linear constants shift by -2 Q b ---------------------------------------------

def _shift(meas, bias_eta, bias_phi):
    q = meas["ttl_quadratic_coefficients"].sel(mosa=list(labels.MOSAS)).values
    return quadratic.linear_shift(q, bias_eta, bias_phi).reshape(-1)


def test_true_angle_offset_shifts_the_linear_constants_by_minus_2qb(chain):
    """The loop holds the *measured* angle; a readout bias b = measured - true puts the true
    angles at eta_m - b, and Q (eta_m - b)^2 = Q eta_m^2 - 2 Q b eta_m + Q b^2: the linear fit in
    the measured angles shifts by -(2 Q_ee b + Q_ep b) (eta), -(2 Q_pp b + Q_ep b) (phi).
    Measured: within 1e-8 of that."""
    _, _, jit, run = chain
    biased = jit.copy(deep=True)
    biased["dws_eta"] = biased["dws_eta"] - BIAS
    biased["dws_phi"] = biased["dws_phi"] - BIAS
    ref = _estimate(chain, QUAD_ON, "linear")
    ds = _estimate(chain, QUAD_ON, "linear", jitter=biased, tag="true_offset")
    const = _kind(ds, "constant")
    expect = _shift(run(QUAD_ON)[0], BIAS, BIAS)
    got = (ds["estimate"] - ref["estimate"]).values[const]
    assert np.abs(expect).min() > 1e-9  # the shift is far above the fits' numerical floor
    np.testing.assert_allclose(got, expect, rtol=1e-5)
    # the drift terms do not move (the ramp -C1 b (t - t0) is outside the band)
    drift = _kind(ds, "drift")
    assert np.abs((ds["estimate"] - ref["estimate"]).values[drift]).max() < 1e-6 * np.abs(ref["truth"].values[drift]).max()


@pytest.mark.slow  # a second chain re-simulated with measurements and TDI: over 10 s
def test_dws_bias_estimate_equals_a_chain_resimulated_around_the_new_operating_point(chain):
    """The claim-7 re-estimate (``dws_bias`` = b) models the closed loop: the readouts stay, the
    true angles move to -b, and the data gain ΔC·R_true through every channel. It must give the
    estimate of a chain re-simulated with the true angles at -b (measurements and TDI redone),
    for the linear and the quadratic model, and move nothing under linear TTL."""
    _, _, jit, run = chain
    biased = jit.copy(deep=True)
    biased["dws_eta"] = biased["dws_eta"] - BIAS
    biased["dws_phi"] = biased["dws_phi"] - BIAS
    expect = _shift(run(QUAD_ON)[0], BIAS, BIAS)
    for model in ("linear", "quadratic"):
        ref = _estimate(chain, QUAD_ON, model)
        resim = _estimate(chain, QUAD_ON, model, jitter=biased, tag="true_offset")
        inplace = _estimate(chain, QUAD_ON, model, dws_bias=BIAS)
        const = _kind(ref, "constant")
        moved = (inplace["estimate"] - ref["estimate"]).values
        np.testing.assert_allclose(moved[const], (resim["estimate"] - ref["estimate"]).values[const], rtol=1e-4)
        np.testing.assert_allclose(moved[const], expect, rtol=0.02 if model == "quadratic" else 1e-5)
        # the product's truth is the coupling the shifted data carry
        np.testing.assert_allclose((inplace["truth"] - ref["truth"]).values[const], expect, rtol=1e-9)
    lin_ref = _estimate(chain, None, "linear")
    lin = _estimate(chain, None, "linear", dws_bias=BIAS)
    assert float(lin.attrs["ttl_quadratic_magnitude"]) == 0.0
    np.testing.assert_array_equal(lin["estimate"].values, lin_ref["estimate"].values)


def test_linear_shift_formula():
    q = np.array([[[1.0, 2.0, 3.0]]])  # Q_ee, Q_pp, Q_ep
    np.testing.assert_allclose(quadratic.linear_shift(q, 0.5, -0.25), [[[-(2 * 0.5 - 3 * 0.25), -(-2 * 2 * 0.25 + 3 * 0.5)]]])
    # the expansion itself, numerically: Q (x - b)^2 on a grid, fitted with 1, x, x^2
    x = np.linspace(-1, 1, 101)
    b = 0.3
    coef = np.polynomial.polynomial.polyfit(x, 2.0 * (x - b) ** 2, 2)
    assert coef[1] == pytest.approx(quadratic.linear_shift(np.array([2.0, 0.0, 0.0]), b, 0.0)[0])


# (c) defaults unchanged ----------------------------------------------------------------------

def test_quadratic_off_leaves_the_measurements_bit_identical(chain):
    cfg, orb, jit, run = chain
    base, _ = run(None)
    off, _ = run({"enabled": False, "magnitude": 7.0})
    assert "ttl_quadratic_coefficients" not in base and "ttl_quadratic_magnitude" not in base.attrs
    assert set(off.variables) == set(base.variables) and off.attrs == base.attrs
    for name in base.variables:
        np.testing.assert_array_equal(off[name].values, base[name].values, err_msg=name)
    # on: only the ISI carries it; every other array and the linear coefficients are untouched
    on, _ = run(QUAD_ON)
    for name in ("tmi_carrier", "rfi_carrier", "tmi_sideband", "rfi_sideband", "ttl_coefficients",
                 "isi_beatnote_frequency", "phasemeter_filter_taps"):
        np.testing.assert_array_equal(on[name].values, base[name].values, err_msg=name)
    d_ttl = (on["ttl_true"] - base["ttl_true"]).values
    assert np.abs(d_ttl).max() > 0
    np.testing.assert_allclose((on["isi_carrier"] - base["isi_carrier"]).values, d_ttl, rtol=0,
                               atol=1e-9 * np.abs(d_ttl).max())


def test_quadratic_coefficients_have_their_own_streams():
    cfg = validate_config({})
    lin_off = ttl_coefficients(cfg["ttl"], 3, DURATION)
    lin_on = ttl_coefficients(dict(cfg["ttl"], quadratic=QUAD_ON), 3, DURATION)
    np.testing.assert_array_equal(lin_on, lin_off)
    assert quadratic.quadratic_coefficients(cfg["ttl"]["quadratic"], 3) is None
    q = quadratic.quadratic_coefficients(QUAD_ON | {"distribution": "uniform"}, 3)
    assert q.shape == (6, 2, 3) and np.abs(q).max() <= 0.1 and len(np.unique(q)) == 36
    np.testing.assert_array_equal(q, quadratic.quadratic_coefficients(QUAD_ON | {"distribution": "uniform"}, 3))
    assert not np.array_equal(q, quadratic.quadratic_coefficients(QUAD_ON | {"distribution": "uniform"}, 4))
    assert cfg["ttl"]["quadratic"] == {"enabled": False, "distribution": "uniform", "magnitude": 0.1}
    assert cfg["estimation"]["model"] == "linear"


def test_rho_quadratic_is_the_second_order_polynomial():
    rng = np.random.default_rng(0)
    q = rng.uniform(-1, 1, (6, 2, 3))
    eta, phi = rng.standard_normal((2, 6, 50))
    out = quadratic.rho_quadratic(q, 1, eta, phi)
    np.testing.assert_allclose(out, q[:, 1, 0, None] * eta**2 + q[:, 1, 1, None] * phi**2
                               + q[:, 1, 2, None] * eta * phi, rtol=1e-14, atol=1e-15)


def test_linear_model_names_and_regressors_are_unchanged(chain):
    assert estimation.parameter_names() == estimation.parameter_names("linear")
    assert len(estimation.parameter_names()) == 48
    _, orb, jit, run = chain
    meas, _ = run(None)
    from tqpipe.tdi.delays import DelayModel

    t = orb["time"].values[:3000]
    dm = DelayModel(tdi_delays(orb, t, False), FS)
    eta = jit["dws_eta_measured"].sel(mosa=list(labels.MOSAS)).values[:, :3000]
    phi = jit["dws_phi_measured"].sel(mosa=list(labels.MOSAS)).values[:, :3000]
    comb = load_catalogue()["C3_14_r1"]
    lin, sl = estimation.build_regressors(comb, eta, phi, t - t[1500], dm, 31)
    mod, sl2 = estimation.model_regressors(comb, eta, phi, t - t[1500], dm, 31, model="linear")
    np.testing.assert_array_equal(mod, lin)
    full, sl3 = estimation.model_regressors(comb, eta, phi, t - t[1500], dm, 31, model="quadratic")
    assert sl3 == sl == sl2 and full.shape[0] == 84
    np.testing.assert_array_equal(full[:48], lin)
    # quadratic regressors: the same channel applied to eta^2, phi^2, eta*phi (TDI is linear)
    quad, _ = estimation.quadratic_regressors(comb, eta, phi, dm, 31)
    np.testing.assert_array_equal(full[48:], quad)
    w = np.random.default_rng(1).uniform(-1, 1, 36)
    weighted, _ = estimation.quadratic_regressors(comb, eta, phi, dm, 31, weights=w)
    np.testing.assert_allclose(weighted[0], w @ quad, rtol=1e-9, atol=1e-12 * np.abs(w @ quad).max())


# (d) bad config values -------------------------------------------------------------------------

@pytest.mark.parametrize("override, key", [
    ({"estimation": {"model": "cubic"}}, "estimation.model"),
    ({"ttl": {"quadratic": {"magnitude": -1.0}}}, "ttl.quadratic.magnitude"),
    ({"ttl": {"quadratic": {"enabled": "yes"}}}, "ttl.quadratic.enabled"),
    ({"ttl": {"quadratic": {"distribution": "gaussian"}}}, "ttl.quadratic.distribution"),
    ({"ttl": {"quadratic": {"lever_arm": 0.2}}}, "ttl.quadratic"),
])
def test_schema_rejects_bad_values_naming_the_key(override, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        validate_config(override)


@pytest.mark.parametrize("estimators", [["ls", "fd"], ["corrected"]])
def test_unsupported_estimators_are_refused_with_the_quadratic_model(estimators):
    cfg = validate_config({"estimation": {"model": "quadratic", "estimators": estimators}})
    with pytest.raises(ConfigError, match=r"estimation\.estimators.*estimation\.model"):
        check_config(cfg)
    check_config(validate_config({"estimation": {"model": "quadratic", "estimators": ["ls", "iv"]}}))


def test_library_functions_name_the_key():
    with pytest.raises(ValueError, match=r"ttl\.quadratic\.magnitude"):
        quadratic.check_quadratic({"enabled": True, "distribution": "uniform", "magnitude": float("nan")})
    with pytest.raises(ValueError, match=r"ttl\.quadratic\.distribution"):
        quadratic.check_quadratic({"enabled": True, "distribution": "normal", "magnitude": 0.1})
    with pytest.raises(ValueError, match=r"ttl\.quadratic.*lever"):
        quadratic.check_quadratic({"enabled": True, "distribution": "uniform", "magnitude": 0.1, "lever": 1})
    with pytest.raises(ValueError, match=r"estimation\.model"):
        estimation.parameter_names("cubic")


def test_estimate_refuses_bad_model_and_unsupported_estimator(chain):
    cfg, orb, jit, run = chain
    meas, td = run(None)
    inputs = ChannelInputs(orb, jit, meas, td)
    with pytest.raises(ValueError, match=r"estimation\.model"):
        estimate_variant(inputs, load_catalogue(), "C3_14", "hf", dict(cfg["estimation"], model="cubic"),
                         cfg["tdi"])
    with pytest.raises(ValueError, match=r"estimation\.model.*estimation\.estimators"):
        estimate_variant(inputs, load_catalogue(), "C3_14", "hf",
                         dict(cfg["estimation"], model="quadratic", estimators=["fd"]), cfg["tdi"])
