"""The reliability DAG (config/reliability.yaml: every stage kind) through a real SLURM cluster
gives the same products, byte for byte and figures included, as a local run, and the
scheduler's accounting holds one job per rule instance with the rule's own threads, memory and
run time.

Needs the local cluster of workflow/cluster/local-slurm.sh (``start``) and the ``[cluster]``
extra; skipped without them, failed instead when TQPIPE_REQUIRE_CLUSTER=1 (set by .ci/run).
The local run is the reproducibility tests' reference (conftest.reliability_reference), so the
test runs in their xdist group.
"""

from __future__ import annotations

import collections
import os
import re
import shutil
import subprocess
import time
from datetime import datetime, timedelta
from pathlib import Path

import pytest

from tqpipe.dag.runlock import LOCK_NAME

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "workflow" / "cluster" / "local-slurm.sh"
CLUSTER_ARGS = ("--profile", "profiles/slurm", "--workflow-profile", "none",
                "--configfile", "config/reliability.yaml")
#: files under results/ that no rule writes: the placeholder git keeps so the folder exists, and
#: the screenshot tests/test_html_report.py leaves there (`.ci/run` runs the tests before the DAG)
NOT_PRODUCTS = {".gitkeep", "report_screenshot.png", LOCK_NAME}  # the run lock holds its PID


def _cluster_problem() -> str | None:
    """Why the cluster test cannot run here, or None."""
    try:
        import snakemake_executor_plugin_slurm  # noqa: F401
    except ImportError:
        return 'snakemake-executor-plugin-slurm is not installed (pip install -e ".[cluster]")'
    for tool in ("sbatch", "sacct", "scontrol"):
        if shutil.which(tool) is None:
            return f"{tool} is not on PATH"
    res = subprocess.run(["bash", str(SCRIPT), "status"], capture_output=True, text=True, timeout=60)
    if res.returncode != 0:
        return f"no local SLURM cluster is running ({SCRIPT.name} status said:\n{res.stdout}{res.stderr})"
    return None


@pytest.fixture(scope="module")
def cluster_env():
    problem = _cluster_problem()
    if problem:
        if os.environ.get("TQPIPE_REQUIRE_CLUSTER") == "1":
            pytest.fail(f"TQPIPE_REQUIRE_CLUSTER=1 but {problem}")
        pytest.skip(f"{problem}; start one with: {SCRIPT.relative_to(ROOT)} start")
    env = dict(os.environ)
    # the jobs run `python -m snakemake` in the submitting environment (sbatch --export=ALL):
    # make them import this tree's tqpipe whatever is installed
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT / "src"), env.get("PYTHONPATH")) if p)
    return env


@pytest.fixture
def checked_snakemake(snakemake, cluster_env):
    """``checked_snakemake(work, *args)``: Snakemake in the cluster environment, failing the test on an error."""
    def run(work: Path, *args: str) -> subprocess.CompletedProcess:
        res = snakemake(work, *args, env=cluster_env, timeout=1800)
        assert res.returncode == 0, f"snakemake {' '.join(args)} failed in {work}:\n{res.stderr[-4000:]}"
        return res
    return run


def planned_jobs(dry_run_log: str) -> list[dict]:
    """Every job of a ``snakemake -n`` log: rule, wildcard values and requested resources."""
    jobs = []
    for block in re.split(r"\n(?=(?:local)?rule \w+:\n)", dry_run_log):
        head = re.match(r"(local)?rule (\w+):\n", block)
        if not head:
            continue
        fields = dict(re.findall(r"^    (\w+): (.*)$", block, flags=re.M))
        resources = dict(item.split("=", 1) for item in fields.get("resources", "").split(", ") if "=" in item)
        wildcards = [item.split("=", 1)[1] for item in fields.get("wildcards", "").split(", ") if "=" in item]
        jobs.append({"rule": head.group(2), "local": bool(head.group(1)),
                     "wildcards": "_".join(wildcards).replace("/", "_"),
                     "threads": int(fields.get("threads", 1)),
                     "mem_mb": int(resources["mem_mb"]) if "mem_mb" in resources else None,
                     "runtime": int(resources["runtime"]) if "runtime" in resources else None})
    return jobs


def accounted_jobs(workdir: Path, since: datetime) -> list[dict]:
    """The scheduler's records (sacct, from slurmdbd) of the jobs that ran in ``workdir``."""
    fmt = "JobIDRaw,JobName,Comment%200,State,ReqMem,Timelimit,AllocCPUS,WorkDir%400"
    res = subprocess.run(["sacct", "-X", "--parsable2", "--noheader", f"--format={fmt}",
                          "--starttime", since.strftime("%Y-%m-%dT%H:%M:%S"), "--endtime", "now"],
                         capture_output=True, text=True, timeout=60, check=True)
    jobs = []
    for line in res.stdout.splitlines():
        jobid, name, comment, state, reqmem, limit, cpus, where = line.split("|")
        if Path(where).resolve() != workdir.resolve():
            continue
        rule, _, wildcards = comment.removeprefix("rule_").partition("_wildcards_")
        jobs.append({"jobid": jobid, "run": name, "comment": comment, "rule": rule, "wildcards": wildcards,
                     "state": state, "mem_mb": _megabytes(reqmem), "runtime": _minutes(limit),
                     "threads": int(cpus)})
    return jobs


def _megabytes(reqmem: str) -> int:
    value = re.fullmatch(r"(\d+)([MG])n?", reqmem)
    assert value, f"sacct ReqMem {reqmem!r} is not a per-node request in M or G"
    return int(value.group(1)) * (1024 if value.group(2) == "G" else 1)


def _minutes(limit: str) -> int:
    days, _, hms = limit.rpartition("-")
    h, m, s = (int(x) for x in hms.split(":"))
    return (int(days or 0) * 24 + h) * 60 + m + (s > 0)


def product_differences(local: Path, cluster: Path) -> tuple[list[str], int]:
    """Every product file (all files under results/) compared byte for byte."""
    def files(d: Path) -> set[Path]:
        return {p.relative_to(d) for p in d.rglob("*") if p.is_file() and p.name not in NOT_PRODUCTS}
    a, b = files(local), files(cluster)
    diffs = [f"{p}: only in the local run" for p in sorted(a - b)]
    diffs += [f"{p}: only in the cluster run" for p in sorted(b - a)]
    for rel in sorted(a & b):
        if (local / rel).read_bytes() != (cluster / rel).read_bytes():
            diffs.append(f"{rel}: bytes differ ({(local / rel).stat().st_size} vs {(cluster / rel).stat().st_size} B)")
    return diffs, len(a & b)


def test_units_of_the_scheduler_records():
    assert _megabytes("1458M") == 1458 and _megabytes("2G") == 2048
    assert _minutes("00:05:00") == 5 and _minutes("1-02:00:00") == 26 * 60
    log = ("rule tdi:\n    input: a\n    jobid: 3\n    wildcards: mode=single, modulation=off\n"
           "    threads: 2\n    resources: tmpdir=<TBD>, mem_mb=465, mem=465 MB, runtime=5\n\n"
           "localrule all:\n    input: b\n    jobid: 0\n")
    assert planned_jobs(log) == [
        {"rule": "tdi", "local": False, "wildcards": "single_off", "threads": 2, "mem_mb": 465, "runtime": 5},
        {"rule": "all", "local": True, "wildcards": "", "threads": 1, "mem_mb": None, "runtime": None}]


def test_product_comparison_sees_every_difference(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for d in (a, b):
        (d / "figures").mkdir(parents=True)
        (d / "summary.csv").write_text("x\n1\n")
        (d / ".gitkeep").write_text("")
    (a / "figures" / "f.png").write_bytes(b"\x89PNG1")
    (b / "figures" / "f.png").write_bytes(b"\x89PNG2")
    (b / "extra.nc").write_bytes(b"CDF")
    assert product_differences(a, a) == ([], 2)
    diffs, compared = product_differences(a, b)
    assert compared == 2
    assert diffs == ["extra.nc: only in the cluster run", "figures/f.png: bytes differ (5 vs 5 B)"]


@pytest.mark.slow
@pytest.mark.xdist_group("reliability")
def test_the_reliability_dag_on_slurm_matches_a_local_run(checked_snakemake, workdir, reliability_reference):
    local = reliability_reference[2] / "reference" / "results"
    work = workdir("cluster")
    plan = planned_jobs(checked_snakemake(work, "-n", *CLUSTER_ARGS).stdout)
    # the target rule `all` only gathers inputs: Snakemake finishes it itself, nothing to submit
    submitted = [j for j in plan if not j["local"] and j["rule"] != "all"]
    assert submitted, "the dry run planned no job"
    node_mem = int(re.search(r"RealMemory=(\d+)", subprocess.run(
        ["scontrol", "show", "node"], capture_output=True, text=True, check=True).stdout).group(1))
    biggest = max(submitted, key=lambda j: j["mem_mb"])
    assert biggest["mem_mb"] <= node_mem, f"{biggest} asks more memory than the node's RealMemory={node_mem} MB"

    since = datetime.now() - timedelta(minutes=1)
    start = time.monotonic()
    checked_snakemake(work, *CLUSTER_ARGS)
    wall = time.monotonic() - start
    print(f"reliability DAG through SLURM: {wall:.0f} s wall, {len(submitted)} jobs")

    diffs, compared = product_differences(local, work / "results")
    assert not diffs, "cluster and local products differ:\n" + "\n".join(diffs)
    assert compared >= 15, f"only {compared} product files compared"

    records = accounted_jobs(work, since)
    assert len({r["run"] for r in records}) == 1, f"jobs of more than one Snakemake run: {records}"
    assert all(r["state"] == "COMPLETED" for r in records), [r for r in records if r["state"] != "COMPLETED"]
    counts = collections.Counter(r["rule"] for r in records)
    assert counts == collections.Counter(j["rule"] for j in submitted), (
        f"sacct jobs per rule {dict(counts)} != planned {dict(collections.Counter(j['rule'] for j in submitted))}")
    want = sorted((j["rule"], j["wildcards"], j["threads"], j["mem_mb"], j["runtime"]) for j in submitted)
    got = sorted((r["rule"], r["wildcards"], r["threads"], r["mem_mb"], r["runtime"]) for r in records)
    assert got == want, f"submitted resources (rule, wildcards, cpus, mem_mb, minutes) differ:\n{got}\n!=\n{want}"
