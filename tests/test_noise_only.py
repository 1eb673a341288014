"""The noise-only closed-loop realisation of the corrected estimator as a jitter-stage product."""

from __future__ import annotations

import numpy as np
import pytest

from tqpipe.study import channel as one_channel

from tqpipe import stages
from tqpipe.dag import params as stage_params
from tqpipe.physics.closedloop import simulate_jitter
from tqpipe.config import validate_config
from tqpipe.rng import stream_rng

DURATION = 600.0


@pytest.fixture(scope="module")
def products(tmp_path_factory):
    """orbits.nc and single_noise_only.nc written by the stage functions (what the DAG runs)."""
    cfg = validate_config({"duration": DURATION})
    out = tmp_path_factory.mktemp("noise_only")
    stages.run_orbits(stage_params.orbit_params(cfg), out / "orbits.nc")
    stages.run_noise_only_jitter(stage_params.jitter_params(cfg), out / "orbits.nc", "single", out / "single_noise_only.nc")
    return cfg, out


def test_product_is_the_in_job_realisation(products):
    """Bit for bit what the estimate job used to simulate itself (same seed derivation: the
    run's seed and the mode, never the modulation)."""
    cfg, out = products
    orb = stages.read_orbits(out / "orbits.nc")
    got = stages.read_jitter(out / "single_noise_only.nc", fs=cfg["fs"], duration=DURATION)
    # the former analysis.noise_only_jitter, inside every estimate job
    quiet = dict(cfg["closed_loop"])
    quiet["thruster"] = dict(quiet["thruster"], enabled=False)
    quiet["mosa_torque"] = dict(quiet["mosa_torque"], enabled=False)
    sub_seed = int(stream_rng(cfg["seed"], "noise_gram", "single").integers(2**31))
    n = int(round(DURATION * cfg["fs"]))
    want = simulate_jitter(orb["psi"].values, cfg["fs"], n / cfg["fs"], "single", False, quiet, sub_seed,
                           diagnostics=False)
    assert got.attrs["seed"] == sub_seed and got.attrs["stage"] == "jitter_noise_only"
    assert set(got.data_vars) == set(want.data_vars)
    for var in want.data_vars:
        assert got[var].dtype == want[var].dtype and np.array_equal(got[var].values, want[var].values), var
    # DWS sensing noise only: no thruster or motor torque noise drives the satellite
    assert np.any(got["dws_phi_measured"].values != got["dws_phi"].values)


def test_corrected_reads_a_matching_noise_only_product(products):
    cfg, out = products
    sim = stages.read_jitter(out / "single_noise_only.nc")
    with pytest.raises(ValueError, match="noise-only jitter product"):
        one_channel._noise_only_angles(one_channel.ChannelInputs(None, sim, None, None))
    other = sim.assign_attrs(mode="symmetric")
    with pytest.raises(ValueError, match="does not belong"):
        one_channel._noise_only_angles(one_channel.ChannelInputs(None, other, None, None, noise_only=sim))
    angles = one_channel._noise_only_angles(one_channel.ChannelInputs(None, sim, None, None, noise_only=sim))
    np.testing.assert_array_equal(angles["sim_noise"][1], sim["dws_phi_measured"].values - sim["dws_phi"].values)


@pytest.mark.parametrize("estimators, expected", [("[ls, corrected]", 1), ("[ls, iv]", 1), ("[ls]", 1)])
def test_dag_has_one_noise_only_job_per_mode_for_every_estimator(workdir, snakemake, job_counts, estimators,
                                                                 expected):
    """Both modulations of a mode share one noise-only product; every estimate reads it (the
    errors-in-variables prediction of the LS bias), whatever the estimators."""
    work = workdir("dag")
    (work / "noise_only.yaml").write_text(
        f"duration: 3600.0\nestimation: {{estimators: {estimators}}}\n"
        "variants: {modes: [single], modulations: ['off', 'on'], channels: [C3_14], bands: [hf],\n"
        "           dws_bias_check: {enabled: false}}\n"
        "figures: {noise_budget: {variants: []}, channel_comparisons: {}}\n")
    res = snakemake(work, "-n", "--configfile", "noise_only.yaml", timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    jobs = job_counts(res.stdout)
    assert jobs.get("jitter_noise_only", 0) == expected and jobs["jitter"] == 2 and jobs["estimate"] == 2
    assert ("results/jitter/single_noise_only.nc" in res.stdout) == bool(expected)
