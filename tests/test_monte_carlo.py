"""Monte Carlo over seeds (``docs/stages.md``): the seed rule, the aggregation, and the DAG run for real."""

from __future__ import annotations

import csv
import filecmp
import io
import re
import shutil

import numpy as np
import pytest
import xarray as xr

from tqpipe.study import feasibility
from tqpipe.study import monte_carlo as mc
from tqpipe.dag.validate import build_config
from tqpipe.config import ConfigError, load_config, validate_config
from tqpipe.estimation import parameter_names
from tqpipe.study.claims import CLAIM_MEASURES, evaluate_claims
from tqpipe.study.keys import Key
from tqpipe.study.summary import claims


# ---- the seed rule and bad configs

SMALL = {"duration": 3600.0, "figures": {"noise_budget": {"variants": []}}}


def test_a_count_derives_the_seeds_from_the_root_seed_and_a_list_is_kept():
    cfg = validate_config({"seed": 7, "monte_carlo": {"enabled": True, "seeds": 3}})
    assert mc.seeds(cfg) == [8, 9, 10]
    cfg = validate_config({"seed": 7, "monte_carlo": {"enabled": True, "seeds": [42, 3, 7]}})
    assert mc.seeds(cfg) == [42, 3, 7]
    one = mc.seed_config(cfg, 42)
    assert one["seed"] == 42 and cfg["seed"] == 7 and one["orbit"] == cfg["orbit"]


# bad seed counts and lists in the config: rows of tests/test_config_table.py


def test_the_seed_rule_itself_refuses_what_the_schema_would():
    """Library callers that skip the schema get the same key named."""
    for bad, fragment in ((0, ">= 1"), ([4, 4], "listed twice"), ([2**63], "outside")):
        with pytest.raises(ConfigError, match=rf"monte_carlo\.seeds: .*{re.escape(fragment)}"):
            mc.seeds({"seed": 1, "monte_carlo": {"seeds": bad}})
    with pytest.raises(ConfigError, match=r"monte_carlo\.seeds: .*outside"):
        build_config({**SMALL, "seed": 2**63 - 2, "monte_carlo": {"enabled": True, "seeds": 5}})


# ---- aggregation on synthetic estimate products


def _product(rng: np.random.Generator, sigma_scale: float, estimators=("ls", "iv", "fd")) -> xr.Dataset:
    """An estimate product with the variables the aggregation reads; each estimator's error is
    drawn with std sigma_scale * sigma (a calibrated sigma for sigma_scale = 1)."""
    names = parameter_names()
    freq = np.geomspace(1e-3, 1.0, 20)
    truth = rng.uniform(-3e-3, 3e-3, len(names))
    sigma = np.full(len(names), 1e-4)
    combos = ["ivw", "joint"]
    est = truth + sigma_scale * sigma * rng.standard_normal((len(estimators), len(combos), len(names)))
    residual = rng.uniform(1e-13, 2e-13, (len(estimators), len(combos), 3, freq.size))
    req = np.full((3, freq.size), 3e-13)
    ds = xr.Dataset(
        {"estimate": ("param", est[0, 0]), "truth": ("param", truth), "sigma": ("param", sigma),
         "residual_asd": (("channel", "frequency"), residual[0, 0]), "ttl_asd": (("channel", "frequency"),
                                                                                 residual[0, 0] * 10),
         "requirement_asd": (("channel", "frequency"), req), "requirement_flat_asd": (("channel", "frequency"), req),
         "method_estimate": (("estimator", "combination", "param"), est),
         "method_sigma": (("estimator", "combination", "param"), np.broadcast_to(sigma, est.shape).copy()),
         "method_residual_asd": (("estimator", "combination", "channel", "frequency"), residual)},
        coords={"param": names, "estimator": list(estimators), "combination": combos,
                "channel": ["X", "Y", "Z"], "frequency": freq},
        attrs={"fit_ok": 1, "max_residual_ratio_flat": float((residual[0, 0] / req).max()),
               "worst_channel": "X", "worst_channel_flat": "X", "peak_frequency_index": 0,
               "peak_frequency_index_flat": 0, "spread_ratio": 0.1, "spread_ratio_flat": 0.1})
    return ds


def _per_seed(n: int, sigma_scale: float) -> dict:
    rng = np.random.default_rng(3)
    return {seed: {Key("single", "off", "C3_14", "hf"): _product(rng, sigma_scale)} for seed in range(1, n + 1)}


def _rows(text: str) -> list[dict]:
    return list(csv.DictReader(io.StringIO(text)))


def test_every_estimator_and_combination_in_the_products_gets_rows():
    """A new estimator (here 'fd') is picked up from the estimator coordinate, with no code change;
    ratios missing from a product are computed from its method residual ASD."""
    per_seed = _per_seed(2, 1.0)
    rows = _rows(mc.monte_carlo_csv(per_seed))
    assert [(r["seed"], r["estimator"], r["combination"]) for r in rows[:6]] == [
        ("1", e, c) for e in ("ls", "iv", "fd") for c in ("ivw", "joint")]
    assert len(rows) == 2 * 3 * 2
    assert [r["primary"] for r in rows[:6]] == ["true"] + ["false"] * 5
    ds = per_seed[1][Key("single", "off", "C3_14", "hf")]
    expected = float((ds["method_residual_asd"].sel(estimator="fd", combination="joint") / 3e-13).max())
    assert float(rows[5]["max_residual_ratio_flat"]) == pytest.approx(expected, rel=1e-5)
    pulls = _rows(mc.pulls_csv(per_seed))
    assert len(pulls) == 2 * 3 * 2 * 48
    p = pulls[0]
    assert float(p["pull"]) == pytest.approx(float(p["error"]) / float(p["sigma"]), rel=1e-4)


@pytest.mark.parametrize("scale, low, high", [(1.0, 0.8, 1.0), (3.0, 0.0, 0.05), (0.3, 0.0, 0.05)])
def test_pull_calibration_counts_the_parameters_with_a_pull_std_near_one(scale, low, high):
    """Over 40 seeds, a calibrated sigma puts most of the 48 pull stds in 0.7-1.4; a sigma three
    times too small or too large puts (almost) none there."""
    cal = mc.pull_calibration(_per_seed(40, scale))
    assert len(cal) == 6 and all(c["seeds"] == 40 and c["params"] == 48 for c in cal)
    assert all(low <= c["fraction"] <= high for c in cal), [c["fraction"] for c in cal]
    assert all(c["median_std"] == pytest.approx(scale, rel=0.25) for c in cal)


def test_claims_over_seeds_use_the_single_run_logic():
    """Claim 1 per seed is report.evaluate_claims on that seed's estimates: the count of seeds
    where it holds and its median follow the seeds' own ratios."""
    rng = np.random.default_rng(5)
    per_seed = {}
    for seed, level in zip((1, 2, 3), (0.5, 2.0, 0.8)):
        ds = _product(rng, 1.0)
        ds.attrs.update(max_residual_ratio_flat=level, max_residual_ratio=level, coefficient_rms_error=1e-4,
                        coefficient_rms_truth=1e-3, regressor_noise_to_signal_median=0.1,
                        expected_attenuation_median=0.9, observed_attenuation=0.9, check_chi2=1.0,
                        check_stationarity=1.0, check_subtraction_gain=2.0, check_sigma_prior=0.1,
                        check_condition=10.0, failed_checks="")
        ds["residual_ratio_flat"] = ds["residual_asd"] / ds["requirement_flat_asd"]
        per_seed[seed] = {Key("single", "off", "C3_12", "hf"): ds}
    first = evaluate_claims(per_seed[1], 3600.0)
    assert [(c.text, c.verdict, c.evidence) for c in first] == claims(per_seed[1], 3600.0)
    assert [c.measure for c in first] == list(CLAIM_MEASURES)
    over = mc.claims_over_seeds(per_seed, 3600.0)
    for conv in ("flat", "per_link_nsf"):
        one = over[0]["conventions"][conv]
        assert one["counts"]["PASS"] == 2 and one["counts"]["FAIL"] == 1 and over[0]["seeds"] == 3
        assert one["interval"][0] == pytest.approx(0.8)
        assert over[1]["conventions"][conv]["counts"]["NOT EVALUATED"] == 3
        assert np.isnan(over[1]["conventions"][conv]["interval"][0])
    text = mc.monte_carlo_markdown(per_seed, 3600.0, "test")
    assert "| 1 | " in text and "2 of 3 seeds" in text and "FAIL 1" in text and "| 2 of 3 |" in text


def test_mean_ls_projection_over_seeds_against_the_prediction():
    """The errors-in-variables table: the mean observed projection over seeds, its standard
    error, and the mean prediction beside it."""
    rng = np.random.default_rng(7)
    per_seed = {}
    for seed, (obs, pred) in enumerate(((0.60, 0.62), (0.64, 0.63), (0.62, 0.61)), 1):
        ds = _product(rng, 1.0)
        ds.attrs.update(estimator="ls", observed_projection=obs, predicted_projection=pred,
                        expected_attenuation_median=0.83)
        per_seed[seed] = {Key("single", "off", "C3_14", "hf"): ds}
    lines = mc.projection_markdown(per_seed)
    row = [ln for ln in lines if ln.startswith("| single_off")][0].split(" | ")
    assert row[3] == "3" and row[4].startswith("0.620 ± 0.0115") and row[5] == "0.62" and row[7] == "0.830 |"
    for est in per_seed.values():  # a subtracting estimator other than LS has no prediction to compare
        next(iter(est.values())).attrs["estimator"] = "fd"
    assert mc.projection_markdown(per_seed) == []


# ---- the DAG


def test_disabled_monte_carlo_leaves_the_dag_alone_and_enabled_fans_out_per_seed(workdir, snakemake, job_counts,
                                                                                 tiny_dry_run):
    """Dry runs: ``enabled: false`` schedules exactly the jobs of a config without the section;
    a seed list fans every stage after the orbits out per seed (one orbit job) and the report
    reads monte_carlo.md."""
    work = workdir("dag")
    (work / "off.yaml").write_text("monte_carlo: {enabled: false, seeds: 3}\n")
    (work / "on.yaml").write_text("monte_carlo: {enabled: true, seeds: [5, 9]}\n")
    runs = {"absent": tiny_dry_run.log}  # tiny.yaml alone
    for name in ("off", "on"):
        res = snakemake(work, "-n", "--configfile", "tiny.yaml", f"{name}.yaml")
        assert res.returncode == 0, res.stderr[-2000:]
        runs[name] = res.stdout + res.stderr
    assert job_counts(runs["off"]) == job_counts(runs["absent"])
    assert not any(k.startswith("mc_") or k == "monte_carlo" for k in job_counts(runs["off"]))
    on, base = job_counts(runs["on"]), job_counts(runs["absent"])
    assert on["orbits"] == 1 and on["mc_jitter"] == 2 and on["mc_tdi"] == 2 and on["monte_carlo"] == 1
    assert on["mc_estimate"] == 2 * base["estimate"] and on["mc_estimate_dwsbias"] == 2 * base["estimate_dwsbias"]
    assert "results/monte_carlo/seed9/estimates/" in runs["on"] and "seed5/jitter/single_off.nc" in runs["on"]
    report = runs["on"].split("rule report:", 1)[1].split("\n\n", 1)[0]
    assert "results/monte_carlo.md" in report


# ---- the DAG, run for real

def _numbers(row: dict) -> list[float]:
    return [float(row[k]) for k in ("max_residual_ratio", "max_residual_ratio_flat", "coefficient_rms_error",
                                    "pull_mean", "pull_std")]


@pytest.mark.slow
@pytest.mark.xdist_group("monte_carlo_dag")
def test_two_seed_monte_carlo_runs_shares_the_orbits_and_reproduces_bytes(monte_carlo_dag, snakemake, job_counts,
                                                                         tmp_path):
    """The small Monte Carlo DAG of conftest.MONTE_CARLO_DAG (two seeds, ls and fd), rerun in a copy."""
    jobs = job_counts(monte_carlo_dag.log)
    assert jobs["orbits"] == 1 and jobs["mc_jitter"] == 2 and jobs["mc_estimate"] == 2, jobs
    work = tmp_path / "mc"  # a copy: the shared run stays as it was for the other tests
    shutil.copytree(monte_carlo_dag.work, work, symlinks=True)
    cfg = load_config(work / "config" / "config.yaml", work / "mc.yaml")
    root, seeds = cfg["seed"], mc.seeds(cfg)
    assert seeds == [root + 1, root + 2]
    results = work / "results"

    rows = _rows((results / "monte_carlo.csv").read_text())
    assert sorted({int(r["seed"]) for r in rows}) == seeds
    assert len(rows) == 2 * 1 * 1 * 1 * 2  # seeds x variant x channel x band x (ls: ivw, joint); fd: a bound only
    assert {(r["mode"], r["modulation"], r["channel"], r["band"], r["estimator"]) for r in rows} == {
        ("single", "off", "C3_14", "hf", "ls")}
    assert all(np.isfinite(_numbers(r)).all() and r["fit_ok"] in ("true", "false") for r in rows)
    pulls = _rows((results / "monte_carlo_pulls.csv").read_text())
    assert len(pulls) == 2 * 2 * 48 and all(np.isfinite(float(p["pull"])) for p in pulls)
    assert "### Pull calibration per parameter" in (results / "monte_carlo.md").read_text()
    assert (results / "figures" / "monte_carlo_residual_single_off_C3_14_hf.png").stat().st_size > 0

    # distinct seeds: distinct TTL coefficients and estimates; one shared orbit file at the root seed
    a, b = (xr.open_dataset(results / "monte_carlo" / f"seed{s}" / "estimates" / "single_off_C3_14_hf.nc")
            for s in seeds)
    with a, b:
        assert not np.array_equal(a["estimate"].values, b["estimate"].values)
        assert not np.array_equal(a["truth"].values, b["truth"].values)
        assert (int(a.attrs["seed"]), int(b.attrs["seed"])) == tuple(seeds)
    assert sorted(p.relative_to(results).as_posix() for p in results.rglob("orbits.nc")) == ["orbits.nc"]
    with xr.open_dataset(results / "orbits.nc") as orb:
        assert int(orb.attrs["seed"]) == root
    for s in seeds:
        with xr.open_dataset(results / "monte_carlo" / f"seed{s}" / "jitter" / "single_off.nc") as jit:
            assert int(jit.attrs["seed"]) == s

    # byte-for-byte: delete one seed's products (and the table asked for) and rerun the same command
    seed_dir = results / "monte_carlo" / f"seed{seeds[1]}"
    before = tmp_path / "before"
    shutil.copytree(seed_dir, before)
    shutil.copy(results / "monte_carlo.csv", before / "monte_carlo.csv")
    shutil.copy(results / "monte_carlo_pulls.csv", before / "monte_carlo_pulls.csv")
    shutil.rmtree(seed_dir)
    (results / "monte_carlo.csv").unlink()
    res = snakemake(work, "--cores", "1", *monte_carlo_dag.args, "--", "results/monte_carlo.csv")
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    jobs = job_counts(res.stdout + res.stderr)
    assert "orbits" not in jobs and jobs["mc_jitter"] == 1 and jobs["mc_estimate"] == 1, jobs
    files = sorted(p.relative_to(before) for p in before.rglob("*") if p.is_file() and p.suffix in (".nc", ".csv"))
    assert len(files) >= 6  # jitter, measurements, tdi, estimate + the two tables
    for rel in files:
        again = (results / rel.name) if rel.suffix == ".csv" else seed_dir / rel
        assert filecmp.cmp(before / rel, again, shallow=False), rel


def test_cramer_rao_bound_over_seeds_counts_the_seeds_it_permits():
    """The bound table: median bound over seeds and in how many seeds it is below the flat
    requirement; the claims table says, per claim, in how many seeds the bound of the estimates
    it rests on permits the requirement."""
    per_seed = {}
    for seed, ratio in zip((1, 2, 3), (0.5, 0.8, 2.0)):
        ds = _product(np.random.default_rng(seed), 1.0)
        nf = ds.sizes["frequency"]
        req = ds["requirement_flat_asd"].values
        bc = ("bound", "channel")
        # Y carries the worst bound: the verdict and the bound look at X, Y, Z alike
        worst_in_y = np.array([0.9, 1.0, 0.8])
        ds = ds.assign_coords(bound=["band", "fd"]).assign(
            bound_error_asd=(("bound", "channel", "frequency"), np.full((2, 3, nf), 0.6 * ratio * 3e-13)
                             * worst_in_y[None, :, None]),
            bound_residual_asd=(("bound", "channel", "frequency"), np.full((2, 3, nf), ratio * 3e-13)
                                * worst_in_y[None, :, None]),
            bound_floor_asd=(("channel", "frequency"), np.full((3, nf), 0.8 * ratio * 3e-13) * worst_in_y[:, None]),
            bound_residual_ratio_flat=(bc, np.full((2, 3), ratio) * worst_in_y),
            bound_residual_ratio=(bc, np.full((2, 3), 3 * ratio) * worst_in_y),
            bound_band_low=(("bound",), np.array([0.1, 1e-3])), bound_band_high=(("bound",), np.array([1.0, 1.0])),
            bound_channels=(("bound",), np.array(["C3_12_r1+C3_12_r2+C3_12_r3"] * 2)),
            floor_ratio_flat=(bc, np.full((2, 3), 0.8 * ratio) * worst_in_y),
            floor_ratio=(bc, np.full((2, 3), 2.4 * ratio) * worst_in_y),
            achieved_residual_ratio_flat=(bc, np.full((2, 3), 2 * ratio)),
            achieved_residual_ratio=(bc, np.full((2, 3), 6 * ratio)),
            bound_estimator=(("bound",), np.array(["ls", "fd"])),
            bound_duration=(("bound",), np.full(2, 21600.0)))
        ds.attrs["band"] = "hf"
        assert float(np.max(ds["bound_residual_asd"].values[0] / req)) == pytest.approx(ratio)
        worst = [r for r in feasibility.worst_records(ds) if r.bound == "band"][0]
        assert worst.limiting == "Y" and worst.ratio_flat == pytest.approx(ratio)
        per_seed[seed] = {Key("single", "off", "C3_12", "hf"): ds}
    lines = mc.bounds_markdown(per_seed)
    rows = [ln for ln in lines if ln.startswith("| single_off")]
    assert [(r.split(" | ")[2], r.split(" | ")[3]) for r in rows] == [
        ("fd", "per_link_nsf"), ("fd", "flat"), ("hf", "per_link_nsf"), ("hf", "flat")]
    flat = [r for r in rows if r.split(" | ")[3] == "flat"]
    assert all(r.endswith("in 2 of 3 seeds |") for r in flat)
    assert all(r.endswith("in 0 of 3 seeds |") for r in rows if r.split(" | ")[3] == "per_link_nsf")
    # days: error 0.36 r^2 with floor 0.64 r^2 at ratio 1 scale; seed 3 (floor 1.6 r) never
    assert "inf" not in flat[0].split(" | ")[6]
    from tqpipe.study.claims import bound_permits

    assert [bound_permits(per_seed[s], 0)["flat"] for s in (1, 2, 3)] == [True, True, False]  # claim 1: C3_12 hf
    assert [bound_permits(per_seed[s], 0)["per_link_nsf"] for s in (1, 2, 3)] == [False, False, False]
    assert bound_permits(per_seed[1], 1) is None  # claim 2 rests on the lf estimate, absent here
