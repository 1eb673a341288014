"""The phasemeter's anti-aliasing filter (tqpipe.physics.phasemeter): response, zero phase, and the
polyphase branch that stands for the physics-rate path of series band-limited at fs."""

import numpy as np
import pytest
from scipy import fft

from tqpipe.physics import phasemeter
from tqpipe.rng import stream_rng

FS = 5.0
CFG = {"pass_band": 1.1, "stop_band": 1.5, "attenuation": 200.0}


@pytest.fixture(scope="module")
def aa():
    return phasemeter.design(FS, 4, CFG)


def test_measured_response_meets_its_specification(aa):
    attrs = aa.attrs(CFG["pass_band"], CFG["stop_band"])
    # Kaiser designs hit the attenuation to within a few dB; the ripple is 10^(-dB/20)
    assert attrs["aa_stop_attenuation_db"] > 195
    assert attrs["aa_pass_ripple"] < 1e-9
    f = np.array([0.0, 0.5, 1.0, 1.1, 1.3, 1.5, 2.5, 5.0, 10.0])
    r = aa.response(f)
    np.testing.assert_allclose(r[:4], 1.0, atol=1e-9)
    assert 0.1 < r[4] < 0.9 and np.all(r[5:] < 1e-9)
    assert attrs["aa_group_delay_compensated"] == pytest.approx(aa.half_physics / 20.0)


def test_filter_is_zero_phase_and_its_centre_falls_on_an_output_sample(aa):
    h = aa.taps_physics
    np.testing.assert_array_equal(h, h[::-1])
    assert aa.half_physics % aa.oversample == 0
    g = aa.taps
    np.testing.assert_array_equal(g, g[::-1])
    assert g.sum() == pytest.approx(1.0, abs=1e-9)


def test_polyphase_branch_equals_physics_rate_filtering_of_a_band_limited_series(aa):
    """A series band-limited below fs/2, ideally up-sampled to the physics rate, filtered by h
    and decimated, equals the same series filtered at fs by g."""
    n = 4000
    rng = stream_rng(1, "test", "polyphase")
    spec = fft.rfft(rng.standard_normal(n))
    x = fft.irfft(spec, n)
    # ideal (periodic) up-sampling by 4: zero-pad the spectrum
    up = fft.irfft(np.concatenate([spec, np.zeros(4 * n // 2 + 1 - spec.size)]), 4 * n) * 4
    c, k = aa.half_physics, aa.oversample
    m = n - 2 * aa.half_length
    physics = aa.decimate(up[0: k * (m - 1) + 2 * c + 1])
    direct = aa.apply(x)
    assert physics.shape == direct.shape == (m,)
    # agreement to the stop-band leakage of the images (and the periodic wrap, absent here)
    np.testing.assert_allclose(physics, direct, rtol=0, atol=1e-8 * np.abs(x).max())


def test_out_of_band_content_is_removed_before_decimation(aa):
    """A 3 Hz tone at the physics rate would alias to 2 Hz at fs = 5 Hz; the filter removes it."""
    t = np.arange(20 * 4000) / 20.0
    out = aa.decimate(np.sin(2 * np.pi * 3.0 * t))
    assert np.abs(out).max() < 1e-9
    inband = aa.decimate(np.sin(2 * np.pi * 0.5 * t))
    t_out = t[aa.half_physics::aa.oversample][: inband.size]  # centre-stamped: no delay
    np.testing.assert_allclose(inband, np.sin(2 * np.pi * 0.5 * t_out), rtol=0, atol=1e-9)


@pytest.mark.parametrize("cfg, message", [
    ({"pass_band": 1.1, "stop_band": 3.0, "attenuation": 200.0}, "stop_band"),
    ({"pass_band": 1.6, "stop_band": 1.5, "attenuation": 200.0}, "pass_band"),
    ({"pass_band": 1.1, "stop_band": 1.5, "attenuation": 10.0}, "attenuation"),
])
def test_bad_filter_config_names_the_key(cfg, message):
    with pytest.raises(ValueError, match=f"instrument.anti_aliasing.*{message}|{message}.*instrument.anti_aliasing"):
        phasemeter.design(FS, 4, cfg)


def test_taps_from_a_file_are_checked(aa):
    assert phasemeter.from_taps(aa.taps_physics, 4, FS).half_length == aa.half_length
    with pytest.raises(ValueError, match="taps"):
        phasemeter.from_taps(aa.taps_physics[:-1], 4, FS)
