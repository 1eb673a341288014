"""Fit self-checks (tqpipe.selfcheck) and the band-pass edge: injected faults are flagged,
clean fits are not."""

import numpy as np
import pytest
from scipy import signal

from tqpipe import estimation
from tqpipe.estimation import selfcheck
from tqpipe.rng import stream_rng

FS = 5.0
LF = (0.01, 0.1)
BOUNDS = {"chi2_max": 100.0, "stationarity_max": 3.0, "subtraction_gain_min": 1.0, "subtraction_harm_max": 0.05,
          "subtraction_harm_sigma": 3.0, "sigma_prior_max": 1.0, "condition_max": 1e8,
          "glitch_max": 100.0}


def _coloured(rng, n, band, scale):
    """Gaussian noise band-limited to ``band`` (Hz), rms ~``scale``."""
    sos = signal.butter(4, band, btype="bandpass", fs=FS, output="sos")
    x = signal.sosfilt(sos, rng.standard_normal(n))
    return scale * x / x.std()


def _lf_problem(seed: int, out_of_band_rms: float, n: int = 36000):
    """Six regressors and noise in the lf band, plus out-of-band content in the data like the
    laser interpolation residual of an instrument without anti-aliasing (2-2.45 Hz noise)."""
    rng = stream_rng(seed, "test", "selfcheck")
    a = np.array([_coloured(rng, n, (0.005, 0.2), 1e-9) for _ in range(6)])
    truth = rng.uniform(-3e-3, 3e-3, 6)
    noise = _coloured(rng, n, (0.005, 0.2), 1e-13)
    return a, a.T @ truth + noise + _coloured(rng, n, (2.0, 2.45), out_of_band_rms)


def test_filter_edge_is_the_impulse_response_settling_time():
    lf = estimation.filter_edge(FS, LF, 8, 1e-6)
    hf = estimation.filter_edge(FS, (0.1, 1.0), 8, 1e-6)
    assert 900 < lf < 1200 and 80 < hf < 120  # ~10x apart: the settling time scales with 1/f_low
    assert estimation.filter_edge(FS, LF, 8, 1e-3) < lf  # a looser tolerance settles sooner
    with pytest.raises(ValueError, match="tolerance"):
        estimation.filter_edge(FS, LF, 8, 2.0)


def test_a_300_s_edge_with_out_of_band_content_is_flagged_and_the_settled_edge_is_not():
    """The old processing (scipy's short default padding, then a fixed 300 s cut) against the
    current one (long odd-reflection padding, cut at the settling time), with out-of-band
    content 1e7 (as without anti-aliasing) and 1e3 times the in-band noise."""
    stat = {}
    for level in (1e-6, 1e-10):
        a, y = _lf_problem(1, level)
        old = estimation.edge_cut(estimation.bandpass(y, FS, LF, 8), estimation.bandpass(a, FS, LF, 8), FS, LF,
                                  edge=300.0)
        new = estimation.prepare(y, a, FS, LF)
        for label, (yy, aa) in (("fixed 300 s", old), ("settled", new)):
            stat[(label, level)] = selfcheck.stationarity(estimation.linear_estimate(yy, aa, "ls").residual)
    print(stat)
    assert stat[("fixed 300 s", 1e-6)] > BOUNDS["stationarity_max"]
    assert stat[("settled", 1e-10)] < 1.5
    # 1e7 is beyond what a 1e-6 settling tolerance can hold: not hidden, the check flags it too
    assert stat[("settled", 1e-6)] > BOUNDS["stationarity_max"]


def test_chi2_flags_a_residual_100x_the_model_and_passes_a_clean_one():
    rng = stream_rng(2, "test", "chi2")
    n = 20000
    noise = _coloured(rng, n, (0.05, 1.5), 1e-13)
    other = _coloured(rng, n, (0.05, 1.5), 1e-13)  # an independent realisation of the same spectrum
    band = (0.1, 1.0)
    clean = selfcheck.chi2_dof(other, noise, FS, band)
    bad = selfcheck.chi2_dof(100 * other, noise, FS, band)
    assert 0.7 < clean < 1.4
    assert bad > 5e3
    ok, failed = selfcheck.verdict({"chi2": bad, "stationarity": 1.0, "subtraction_gain": 2.0,
                                    "subtraction_harm": 0.0, "sigma_prior": 0.1, "condition": 10.0, "glitch": 2.0}, BOUNDS)
    assert not ok and failed == ["chi2"]
    # no noise at all (a noiseless simulation): not applicable, not failed
    assert np.isnan(selfcheck.chi2_dof(other, 0 * noise, FS, band, data_rms=1e-12))


def test_a_band_with_no_signal_is_flagged_by_sigma_against_the_prior():
    rng = stream_rng(3, "test", "nosignal")
    n = 36000
    # regressors with content in 0.6-1.2 Hz only; fitting 0.01-0.1 Hz sees next to nothing
    a = np.array([_coloured(rng, n, (0.6, 1.2), 1e-9) for _ in range(6)])
    truth = rng.uniform(-3e-3, 3e-3, 6)
    noise = _coloured(rng, n, (0.005, 1.5), 1e-13)
    y = a.T @ truth + noise
    ratios = {}
    for label, band in (("signal band", (0.6, 1.2)), ("empty band", LF)):
        yy, aa = estimation.prepare(y, a, FS, band)
        fit = estimation.linear_estimate(yy, aa, "ls")
        ratios[label] = float(np.sqrt(np.diag(fit.covariance())).max() / 3e-3)
    print(ratios)
    assert ratios["signal band"] < 0.1
    assert ratios["empty band"] > BOUNDS["sigma_prior_max"]


def test_subtraction_gain_below_one_when_the_residual_exceeds_the_ttl():
    f = np.logspace(-3, 0, 31)
    ttl = np.vstack([np.full(31, 2.0), np.full(31, 3.0)])
    assert selfcheck.subtraction_gain(f, ttl, ttl / 10) == pytest.approx(10.0)
    assert selfcheck.subtraction_gain(f, ttl, np.vstack([ttl[0] / 10, ttl[1] * 2])) == pytest.approx(0.5)


def test_verdict_names_every_failed_check_in_order():
    values = {"chi2": 1e4, "stationarity": 50.0, "subtraction_gain": 0.5, "subtraction_harm": 0.5, "sigma_prior": 30.0,
              "condition": 1e9, "glitch": 1e6}
    ok, failed = selfcheck.verdict(values, BOUNDS)
    assert not ok and failed == ["chi2", "stationarity", "subtraction_gain", "subtraction_harm", "sigma_prior",
                                 "condition", "glitch"]
    ok, failed = selfcheck.verdict(dict(values, chi2=float("nan"), stationarity=1.0, subtraction_gain=3.0,
                                        subtraction_harm=0.0, sigma_prior=0.2, condition=5.0,
                                        glitch=float("nan")), BOUNDS)
    assert ok and failed == []


def _harm_case(seed: int, added_rms: float, independent_noise: bool = False):
    """A Michelson channel over 2 h: red instrument noise plus a TTL dominating below 0.1 Hz;
    the estimated TTL is 0.9 of the truth plus ``added_rms`` of 0.35-1 Hz noise (the fault:
    the subtraction adds noise at the top of the band). Returns the self-check inputs."""
    from tqpipe.spectra import tdi_asd, tdi_asd_averages

    rng = stream_rng(seed, "test", "harm")
    n = 36000
    noise = _coloured(rng, n, (1e-4, 1.5), 1e-12) + _coloured(rng, n, (1e-4, 0.05), 1e-11)
    ttl = _coloured(rng, n, (1e-3, 0.1), 1e-10)
    est = 0.9 * ttl + (_coloured(rng, n, (0.35, 1.0), added_rms) if added_rms else 0.0)
    # independent_noise: the channel after subtraction carries a new realisation of its noise,
    # so before and after scatter independently (harsher than a real subtraction)
    after_noise = _coloured(rng, n, (1e-4, 1.5), 1e-12) + _coloured(rng, n, (1e-4, 0.05), 1e-11) \
        if independent_noise else noise
    kw = {"fmin": 1e-4, "fmax": 1.0}
    f, before = tdi_asd(noise + ttl, FS, **kw)
    after = tdi_asd(after_noise + ttl - est, FS, **kw)[1]
    ttl_asd, residual = tdi_asd(ttl, FS, **kw)[1], tdi_asd(ttl - est, FS, **kw)[1]
    f_k, k, width = tdi_asd_averages(n, FS, **kw)
    assert np.array_equal(f, f_k)
    raises = selfcheck.subtraction_raises(before, after, k, BOUNDS["subtraction_harm_sigma"])
    values = {"chi2": 1.0, "stationarity": 1.0, "subtraction_gain": selfcheck.subtraction_gain(f, ttl_asd, residual),
              "subtraction_harm": selfcheck.subtraction_harm(raises, width), "sigma_prior": 0.1, "condition": 10.0, "glitch": 2.0}
    return f, raises[0], values


def test_subtraction_that_adds_noise_at_the_top_of_the_band_is_flagged_bin_by_bin():
    """The fault lowers the band's integral (integrated gain >= 1, not flagged) while raising X
    above 0.35 Hz: the per-frequency check flags it, and the flagged bins are those above 0.35 Hz."""
    f, raises, values = _harm_case(11, 3e-12)
    assert values["subtraction_gain"] >= BOUNDS["subtraction_gain_min"]  # measured 9.6
    ok, failed = selfcheck.verdict(values, BOUNDS)
    assert not ok and failed == ["subtraction_harm"]
    assert np.all(f[raises] > 0.3) and raises[f > 0.45].all()
    assert values["subtraction_harm"] > 0.1  # measured 0.19: 0.35-1 Hz is 0.5 of the 2.7 decades 2 h resolve


@pytest.mark.parametrize("independent", [False, True])
def test_a_clean_subtraction_is_not_flagged_by_the_scatter(independent):
    """Same channel, no added noise: after <= before, nothing flagged. With an independent noise
    realisation after the subtraction (each ASD scattering on its own) the 3-sigma criterion
    still stays below the bound."""
    for seed in (11, 12, 13):
        _, raises, values = _harm_case(seed, 0.0, independent_noise=independent)
        ok, failed = selfcheck.verdict(values, BOUNDS)
        assert ok, (seed, failed, values)
        if not independent:
            assert not raises.any()


def test_subtraction_harm_weights_bins_by_their_width_in_decades():
    raises = np.array([[True, False, False], [True, True, False]])
    assert selfcheck.subtraction_harm(raises, np.array([0.1, 0.1, 0.05])) == pytest.approx(0.2 / 0.25)
    with pytest.raises(ValueError, match="frequency grid"):
        selfcheck.subtraction_harm(raises, np.array([0.1, 0.1]))
    with pytest.raises(ValueError, match="subtraction_harm_sigma"):
        selfcheck.subtraction_raises(np.ones(3), np.ones(3), np.ones(3), 0.0)


def test_the_glitch_ratio_separates_a_glitch_from_red_stationary_noise():
    rng = stream_rng(3, "test", "glitch")
    red = np.cumsum(rng.normal(size=36_000)) + 30.0 * rng.normal(size=36_000)  # random walk + white
    ratio, _ = selfcheck.glitch_ratio(red, 50)
    assert ratio < 3.0  # measured 1.88
    glitched = red.copy()
    glitched[20_010:20_060] *= 1000.0
    ratio, start = selfcheck.glitch_ratio(glitched, 50)
    assert ratio > 1e5 and start == 20_000
    assert np.isnan(selfcheck.glitch_ratio(red[:400], 50)[0])  # 7 windows: no median to speak of
