"""A variant's estimate job (tqpipe.stages.run_estimates): its null channels one after the other
on inputs read once, the bound's spectra in X, Y, Z computed once, and every product the bytes
of a job of its channel alone, with what does not depend on the null channel computed once."""

import numpy as np
import pytest

from tqpipe import estimation, stages
from tqpipe.config import validate_config
from tqpipe.dag import params as stage_params
from tqpipe.study import bands, feasibility, requirement
from tqpipe.study import channel as channel_module

DURATION = 600.0  # fd's band starts at 0.01 Hz: no Fourier bin below 1/600 Hz
ROTATIONS = [f"{family}_r{k}" for family in ("C3_14", "C3_12") for k in (1, 2, 3)]


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    """10 min of the default chain (every noise on, single/off) with the rotations of two families."""
    cfg = validate_config({"duration": DURATION, "tdi": {"channels": ["X", "Y", "Z", *ROTATIONS]},
                           "estimation": {"estimators": ["ls", "fd"], "edge_tolerance": 1.0e-2,
                                          "fd": {"band": [0.01, 1.0]}}})
    folder = tmp_path_factory.mktemp("variant_estimate")
    f = {k: folder / f"{k}.nc" for k in ("orbits", "jitter", "noise_only", "measurements", "tdi")}
    stages.run_orbits(stage_params.orbit_params(cfg), f["orbits"])
    stages.run_jitter(stage_params.jitter_params(cfg), f["orbits"], "single", "off", f["jitter"])
    stages.run_noise_only_jitter(stage_params.jitter_params(cfg), f["orbits"], "single", f["noise_only"])
    stages.run_measurements(stage_params.measurement_params(cfg), f["orbits"], f["jitter"], f["measurements"])
    stages.run_tdi_stage(stage_params.tdi_params(cfg), f["orbits"], f["measurements"], f["tdi"])
    return stage_params.estimate_params(cfg), f, folder


def _counting_cross_psd(monkeypatch) -> list:
    calls = []
    original = feasibility.tdi_cross_psd

    def counted(x, *args, **kwargs):
        calls.append(x.shape)
        return original(x, *args, **kwargs)

    monkeypatch.setattr(feasibility, "tdi_cross_psd", counted)
    return calls


def _counting(monkeypatch, module, name) -> list:
    calls = []
    original = getattr(module, name)

    def counted(*args, **kwargs):
        calls.append(1)
        return original(*args, **kwargs)

    monkeypatch.setattr(module, name, counted)
    return calls


def test_each_product_of_a_variant_job_is_the_bytes_of_its_channel_alone(chain, monkeypatch):
    params, f, folder = chain
    calls = _counting_cross_psd(monkeypatch)
    # what does not depend on the null channel: the phasemeter filtering of the angles, the true
    # TTL in X, Y, Z, the requirement curves, the angles' noise-to-signal
    counted = {name: _counting(monkeypatch, module, name) for module, name in
               ((estimation.FilteredAngles, "__init__"), (channel_module, "_xyz_series"),
                (requirement, "curves_on_bins"), (bands, "dws_noise_to_signal"))}
    both = {c: {"hf": folder / f"both_{c}.nc"} for c in ("C3_14", "C3_12")}
    stages.run_estimates(params, f, both)
    shared_calls = len(calls)
    shared_counts = {name: len(c) for name, c in counted.items()}
    for channel in both:
        alone = folder / f"alone_{channel}.nc"
        stages.run_estimate(params, f, channel, {"hf": alone})
        assert both[channel]["hf"].read_bytes() == alone.read_bytes(), channel
    alone_calls = (len(calls) - shared_calls) / 2
    # fd ran: its sensing-noise bound asks for X, Y, Z; the second channel computed none again
    assert alone_calls >= 3 and shared_calls == alone_calls, (shared_calls, alone_calls)
    alone_counts = {name: (len(c) - shared_counts[name]) / 2 for name, c in counted.items()}
    assert all(n >= 1 for n in alone_counts.values()) and shared_counts == alone_counts, (shared_counts, alone_counts)


def test_spectra_are_shared_only_on_the_same_window(chain):
    """Another common range (a longer valid slice of one window series) is another key."""
    window = {"true_X": (np.zeros(100), slice(10, 110))}
    inputs = feasibility.BoundInputs({"X": {}}, {}, (None, None), (None, None), None, None, 21, None, np.zeros(48))
    shared: dict = {}
    a = feasibility.ChannelSpectra(inputs, window, 5.0, {"fmin": 1e-3, "fmax": 1.0}, shared=shared)
    b = feasibility.ChannelSpectra(inputs, dict(window), 5.0, {"fmin": 1e-3, "fmax": 1.0}, shared=shared)
    c = feasibility.ChannelSpectra(inputs, {"true_X": (np.zeros(101), slice(10, 111))}, 5.0,
                                   {"fmin": 1e-3, "fmax": 1.0}, shared=shared)
    d = feasibility.ChannelSpectra(inputs, window, 5.0, {"fmin": 1e-3, "fmax": 1.0}, with_noise=True, shared=shared)
    assert a._cross is b._cross and a._cross is not c._cross and a._cross is not d._cross
    assert len(shared) == 3
