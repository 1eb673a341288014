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


def test_the_noise_only_regressors_are_freed_before_fds_fits(chain, monkeypatch, tmp_path):
    """fd's errors-in-variables term reads the noise-only realisation's regressors through its
    transforms only: by its first fit no array of theirs is alive (they are the size of the
    measured regressors), and the products keep their bytes."""
    import weakref

    from tqpipe.estimation import frequency

    params, f, folder = chain
    noise_only = []  # weak references to the noise-only sets' arrays, per regressor pass that built them
    original_regressors = estimation.channel_regressors

    def recorded(combination, angles, kinds, *args, **kwargs):
        out = original_regressors(combination, angles, kinds, *args, **kwargs)
        owners = []
        for k, regs in zip(kinds, out[0]):
            if k in ("sim_measured", "sim_noise"):
                while regs.base is not None:  # the array that owns the memory, not a view of it
                    regs = regs.base
                owners.append(weakref.ref(regs))
        if owners:
            noise_only.append(owners)
        return out

    alive_at_fit = []
    original_estimate = frequency._estimate

    def estimate(sp, *args, **kwargs):
        if sp.sim_a is not None and not alive_at_fit:  # the first EIV-corrected fit
            alive_at_fit.append(sum(ref() is not None for refs in noise_only for ref in refs))
        return original_estimate(sp, *args, **kwargs)

    monkeypatch.setattr(estimation, "channel_regressors", recorded)
    monkeypatch.setattr(frequency, "_estimate", estimate)
    out = tmp_path / "C3_14.nc"
    stages.run_estimate(params, f, "C3_14", {"hf": out})
    assert len(noise_only) == 3, "one pass with the noise-only sets per rotation"
    assert alive_at_fit == [0], f"{alive_at_fit} noise-only regressor block(s) still alive at fd's first fit"
    reference = folder / "alone_C3_14.nc"
    if reference.exists():  # written by the test above: the same bytes
        assert out.read_bytes() == reference.read_bytes()


def test_plain_fd_beside_corrected_still_gets_the_noise_only_products(chain, tmp_path):
    """With fd's errors-in-variables term off, fd reads no noise-only regressors, but corrected's
    noise Gram and the EIV prediction still do: their products are formed before fd all the same
    (10 min of data: corrected is then refused for its noise Gram's size, not for a missing one)."""
    import copy

    import xarray as xr

    params, f, _ = chain
    params = copy.deepcopy(params)
    params["estimation"]["estimators"] = ["ls", "corrected", "fd"]
    params["estimation"]["fd"]["eiv_correction"] = False
    out = tmp_path / "C3_14.nc"
    stages.run_estimate(params, f, "C3_14", {"hf": out})
    with xr.open_dataset(out) as ds:
        assert int(ds.attrs["fd_eiv_corrected"]) == 0
        refused = ds.attrs.get("estimators_not_applicable", "")
        assert "noise_gram (p, p) is required" not in refused, refused
        assert "corrected" in ds["method_estimate"].estimator.values or "not positive definite" in refused, refused
        assert "eiv_predicted_estimate" in ds and np.all(np.isfinite(ds["eiv_predicted_estimate"].values))
