"""The Wiener subtraction: its gain from the spectra, and what applying it does to a series."""

import numpy as np
import pytest
from scipy import signal

from tqpipe.estimation import wiener
from tqpipe.rng import stream_rng
from tqpipe.spectra import tdi_asd

FS = 5.0
N = 36000  # 2 h


def _model_and_truth(seed: int = 3):
    """A red 'TTL' s and the model s + e with white 'injected' noise e above s at high frequencies."""
    rng = stream_rng(seed, "wiener")
    s = signal.lfilter([1.0], [1.0, -0.999], signal.lfilter([1.0], [1.0, -0.99], rng.standard_normal(N))) * 1e-14
    e = rng.standard_normal(N) * 2e-13
    return s, s + e, e


def test_the_gain_is_one_minus_the_injected_share_clipped():
    model = np.array([4.0, 4.0, 4.0, 4.0])
    diff = np.array([0.0, 2.0, 8.0, 20.0])
    np.testing.assert_allclose(wiener.wiener_gain(model, diff, "primary"), [1.0, 0.75, 0.0, 0.0])
    np.testing.assert_allclose(wiener.wiener_gain(model, diff, "average"), [1.0, 0.875, 0.5, 0.0])
    with pytest.raises(ValueError, match="estimation.dws_readouts"):
        wiener.wiener_gain(model, diff, "both")


def test_a_unit_gain_changes_nothing():
    _, x, _ = _model_and_truth()
    f = np.logspace(-3, 0, 31)
    out = wiener.apply_gain(x, FS, f, np.ones_like(f), pad=5000)
    np.testing.assert_allclose(out, x, rtol=0, atol=1e-12 * np.abs(x).max())


def test_where_the_injected_noise_dominates_the_wiener_residual_is_lower_and_never_higher():
    s, x, e = _model_and_truth()
    kw = {"fmin": 1e-3, "fmax": 1.0}
    f, model = tdi_asd(x, FS, **kw)
    # the noise probe: a difference of two readouts carries twice the injected power
    probe = np.sqrt(2.0) * stream_rng(4, "wiener", "probe").standard_normal(N) * 2e-13
    gain = wiener.wiener_gain(model**2, tdi_asd(probe, FS, **kw)[1] ** 2, "primary")
    direct = tdi_asd(s - x, FS, **kw)[1]
    optimal = tdi_asd(s - wiener.apply_gain(x, FS, f, gain, pad=5000), FS, **kw)[1]
    injected_dominates = tdi_asd(e, FS, **kw)[1] > 3 * tdi_asd(s, FS, **kw)[1]
    assert injected_dominates.sum() >= 5
    assert np.all(optimal[injected_dominates] < 0.8 * direct[injected_dominates])
    assert np.all(optimal < 1.1 * direct)  # nowhere worse than the direct subtraction, beyond scatter
    assert gain[0] > 0.99 and gain[-1] < 0.2  # all of the model at low frequency, little at the top


def test_claims_gain_a_wiener_section_only_when_an_estimate_carries_it():
    import xarray as xr

    from tqpipe.study.keys import Key
    from tqpipe.study.summary import wiener_lines

    attrs = {"max_residual_ratio": 2.0, "max_residual_ratio_flat": 3.0, "after_over_before_max": 1.5,
             "max_residual_ratio_wiener": 1.9, "max_residual_ratio_flat_wiener": 2.5,
             "after_over_before_max_wiener": 1.0}
    direct = {Key("single", "off", "C3_14", "hf"): xr.Dataset(attrs={k: v for k, v in attrs.items()
                                                                      if "wiener" not in k})}
    assert wiener_lines(direct) == []
    both = {Key("single", "off", "C3_14", "hf"): xr.Dataset(attrs={**attrs, "subtraction": "wiener"})}
    lines = wiener_lines(both)
    assert lines[1] == "## Beyond the paper: the Wiener subtraction"
    assert lines[-1] == "| single_off_C3_14_hf | 2 | 1.9 | 3 | 2.5 | 1.5 | 1 |"
