"""The Snakemake DAG and the command line, run for real on tiny configs."""

import re
from pathlib import Path

import pytest
import yaml

from tqpipe import cli

ROOT = Path(__file__).resolve().parents[1]


def test_the_default_profile_is_found_without_being_named(tiny_dry_run):
    assert "Using workflow specific profile profiles/default" in tiny_dry_run.log


def test_cli_runs_a_stage_and_lists_stages(tmp_path, capsys, tiny_config):
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    assert "orbits" in capsys.readouterr().out
    tiny = tmp_path / "tiny.yaml"
    tiny.write_text(tiny_config)
    out = tmp_path / "o.nc"
    assert cli.main(["orbits", "--config", str(ROOT / "config" / "config.yaml"),
                     "--config", str(tiny), "--out", str(out)]) == 0
    first = out.read_bytes()
    assert cli.main(["orbits", "--config", str(ROOT / "config" / "config.yaml"),
                     "--config", str(tiny), "--out", str(out)]) == 0
    assert out.read_bytes() == first
    bad = tmp_path / "bad.yaml"
    bad.write_text("orbit:\n  radius: -5.0\n")
    assert cli.main(["orbits", "--config", str(bad), "--out", str(tmp_path / "x.nc")]) == 2
    assert "orbit.radius" in capsys.readouterr().err
    assert not (tmp_path / "x.nc").exists()


def test_cli_tdi_search_writes_a_loadable_catalogue(tmp_path):
    from tqpipe.tdi import load_catalogue

    out = tmp_path / "c12.yaml"
    assert cli.main(["tdi", "search", "--links", "12", "--out", str(out), "--quiet"]) == 0
    cat = load_catalogue(extra=[out])
    raw = yaml.safe_load(out.read_text())["combinations"]
    added = [k for k in cat if k in raw]
    assert len(added) >= 1
    # short catalogue names (class, link count, letter or a known definition), path string kept
    assert all(re.fullmatch(r"[SZN]12[a-z]+|\w+_search[a-z]*", k) for k in added), added
    assert all(raw[k]["links"] == 12 and raw[k]["paths"].split()[0][0] in "123" for k in added)


def test_every_job_has_one_thread_and_resources_computed_from_the_duration(tiny_dry_run):
    """Dry runs of a 1 h and a 3 d config: every job declares threads 1 (so Snakemake sets
    the BLAS thread variables of its job to 1) and mem_mb/runtime that grow with the duration."""
    from tqpipe.config import validate_config
    from tqpipe.dag.resources import job_resources

    jobs = [b for b in tiny_dry_run.stdout.split("\nrule ")[1:] if not b.startswith("all")]
    assert jobs and all("threads: 1" in b or "threads:" not in b for b in jobs)
    assert all("mem_mb=" in b and "runtime=" in b for b in jobs), [b[:200] for b in jobs]
    day, three = (validate_config({"duration": d}) for d in (86400.0, 3 * 86400.0))
    # the estimate job measured 3.7 GB at 1 day and 9.4 GB at 3 days: the request covers both
    assert 3700 < job_resources("estimate", day)["mem_mb"] < 6000
    assert job_resources("estimate", three)["mem_mb"] > 9400
    assert job_resources("tdi", three)["runtime"] > job_resources("tdi", day)["runtime"]
    # with fd the estimate job measured 8.4 GB at 1 day: the request covers it
    fd_day = validate_config({"duration": 86400.0, "estimation": {"estimators": ["ls", "fd"]}})
    assert job_resources("estimate", fd_day)["mem_mb"] > 8400
    # the noise budget's length is its own duration
    short = validate_config({"figures": {"noise_budget": {"duration": 3600.0}}})
    assert job_resources("budget", short)["mem_mb"] < job_resources("budget", day)["mem_mb"]
    # a variant's estimate job: its channels one after the other, each in one channel's memory
    one, six = job_resources("estimate", day), job_resources("estimate", day, 6)
    # (minutes, each rounded up)
    assert six["mem_mb"] == one["mem_mb"] and 5 * one["runtime"] < six["runtime"] <= 6 * one["runtime"]
    with pytest.raises(ValueError, match="tasks"):
        job_resources("estimate", day, 0)
