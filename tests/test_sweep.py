"""Parameter sweeps as config (``docs/stages.md``): points, reuse of upstream products, the DAG."""

import pytest

from tqpipe.study import sweep
from tqpipe.config import ConfigError, validate_config

SWEEP = {"enabled": True, "parameters": [
    {"name": "dws_noise", "paths": ["closed_loop.dws.asd"], "factors": [0.1, 1.0]},
    {"name": "isi_readout", "paths": ["noise.readout_isi_carrier.level", "noise.readout_isi_sideband.level"],
     "factors": [0.2]},
    {"name": "ttl_magnitude", "paths": ["ttl.magnitude"], "values": [3.0e-4, 3.0e-3]},
    {"name": "duration", "paths": ["duration"], "values": [21600.0]},
]}


def test_points_labels_values_and_the_baseline_left_out():
    cfg = validate_config({"sweep": SWEEP})
    pts = sweep.points(cfg)
    assert list(pts) == ["dws_noise=x0.1", "isi_readout=x0.2", "ttl_magnitude=0.0003", "duration=21600"]
    p = pts["isi_readout=x0.2"]
    assert p.overrides == (("noise.readout_isi_carrier.level", pytest.approx(1e-13)),
                           ("noise.readout_isi_sideband.level", pytest.approx(0.2 * 7.15e-12)))
    assert pts["ttl_magnitude=0.0003"].factor == pytest.approx(0.1)
    pc = sweep.point_config(cfg, pts["dws_noise=x0.1"])
    assert pc["closed_loop"]["dws"]["asd"] == pytest.approx(1e-9)
    assert pc["sweep"]["enabled"] is False  # a point does not sweep again
    assert cfg["closed_loop"]["dws"]["asd"] == 1e-8  # the base config is not modified
    # points may run fewer estimators than the baseline
    cfg2 = validate_config({"sweep": dict(SWEEP, estimators=["ls"]), "estimation": {"estimators": ["ls", "iv"]}})
    assert sweep.point_config(cfg2, sweep.points(cfg2)["dws_noise=x0.1"])["estimation"]["estimators"] == ["ls"]
    assert sweep.point_config(cfg2, None)["estimation"]["estimators"] == ["ls", "iv"]


def test_stage_keys_reuse_what_a_parameter_does_not_touch():
    pts = sweep.points(validate_config({"sweep": SWEEP}))
    keys = {label: [sweep.stage_key(p, s) for s in sweep.STAGES] for label, p in pts.items()}
    assert keys["isi_readout=x0.2"] == ["base", "base", "isi_readout=x0.2", "isi_readout=x0.2", "isi_readout=x0.2"]
    assert keys["dws_noise=x0.1"][:2] == ["base", "dws_noise=x0.1"]
    assert set(keys["duration=21600"]) == {"duration=21600"}
    assert sweep.upstream_key(pts, "isi_readout=x0.2", "jitter") == "base"
    assert sweep.upstream_key(pts, "base", "tdi") == "base"


@pytest.mark.parametrize("bad, match", [
    ({"name": "x", "paths": ["closed_loop.nope"], "factors": [2.0]}, r"sweep.parameters.0.paths.0: 'closed_loop.nope'"),
    ({"name": "x", "paths": ["variants.modes"], "factors": [2.0]}, r"is not a number"),
    ({"name": "x", "paths": ["duration"]}, r"exactly one of 'values' or 'factors'"),
    ({"name": "x", "paths": ["duration", "fs"], "values": [1.0]}, r"'values' needs a single path"),
])
def test_bad_sweep_entries_name_their_key(bad, match):
    with pytest.raises(ConfigError, match=match):
        sweep.points(validate_config({"sweep": {"enabled": True, "parameters": [bad]}}))


def test_a_point_with_an_invalid_value_names_the_point():
    cfg = validate_config({"sweep": {"enabled": True, "parameters": [
        {"name": "radius", "paths": ["orbit.radius"], "values": [-1.0]}]}})
    pts = sweep.points(cfg)
    with pytest.raises(ConfigError, match=r"sweep point radius=-1: invalid config key orbit.radius"):
        sweep.point_config(cfg, pts["radius=-1"])


def test_readout_sweep_schedules_no_orbit_or_jitter_jobs(workdir, snakemake, job_counts):
    """Acceptance: a sweep over the readout level reuses orbits and jitter."""
    work = workdir("sweep")
    (work / "sweep.yaml").write_text(
        "duration: 3600.0\nvariants: {modes: [single], modulations: ['off'], channels: [C3_12], bands: [hf]}\n"
        "figures: {noise_budget: {variants: []}}\n"
        "sweep:\n  enabled: true\n  estimates: [single_off_C3_12]\n  parameters:\n"
        "    - {name: isi_readout, paths: [noise.readout_isi_carrier.level], factors: [0.2, 0.5, 1.0]}\n")
    res = snakemake(work, "-n", "--configfile", "sweep.yaml", timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    jobs = job_counts(res.stdout)
    assert jobs.get("sweep_orbits", 0) == 0 and jobs.get("sweep_jitter", 0) == 0
    assert jobs["orbits"] == 1 and jobs["jitter"] == 1
    assert jobs["sweep_measurements"] == 2 and jobs["sweep_tdi"] == 2 and jobs["sweep_estimate"] == 2
    assert jobs["sensitivity"] == 1
    assert "results/sweeps/sensitivity/isi_readout=x0.2/estimates/single_off_C3_12_hf.nc" in res.stdout
