"""Whole-DAG reproducibility: every product of the smallest full DAG (config/reliability.yaml)
is byte-identical whatever numba's cache state, the core count, the allocator's thresholds, or a
kill -9 followed by the documented rerun (the same command again).

Runs are compared with each other, never with stored checksums: the physics may change.
One clean run (empty numba cache, ``--cores 1``, glibc's default allocator thresholds,
``reliability_reference`` of conftest.py) is
the reference of every test; the products compared are the netCDF, CSV and Markdown files
(figures are not part of the promise).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

# whole-DAG runs; one xdist worker runs them all (and tests/test_cluster.py's run, which shares
# the reference), so the reference run (conftest.reliability_reference) is made once per session
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("reliability")]


def _temporaries(work: Path) -> list[Path]:
    return sorted(p for p in (work / "results").rglob("*.tmp"))


def test_warm_cache_gives_the_same_bytes(reliability, reliability_reference, copy_project):
    sums, cache, base = reliability_reference
    work = copy_project(base, "warm2")
    reliability.run(work, cache, "--cores", "2")
    assert reliability.checksums(work) == sums


def _kill_when(reliability, work: Path, cache: Path, ready, timeout: float = 600.0) -> None:
    """Start the documented command; kill -9 its whole process group once ``ready()`` holds."""
    proc = subprocess.Popen(reliability.command("--cores", "2"), cwd=work, env=reliability.env(cache), start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.monotonic()
    try:
        while not ready():
            if proc.poll() is not None:
                pytest.fail("the run ended before the kill point was reached")
            if time.monotonic() - t0 > timeout:
                pytest.fail("kill point not reached in time")
            time.sleep(0.002)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def _incomplete(work: Path) -> bool:
    d = work / ".snakemake" / "incomplete"
    return d.is_dir() and any(d.iterdir())


KILL_POINTS = {
    # the first job (orbits) is running
    "first_job": lambda work: _incomplete(work),
    # jitter written, measurements (the largest job) under way
    "mid_dag": lambda work: (work / "results" / "jitter" / "single_off.nc").exists() and _incomplete(work),
    # a product is being written: its temporary file exists
    "during_write": lambda work: bool(_temporaries(work)),
}


def test_kill_9_at_each_point_then_rerun_on_a_cold_cache_gives_the_same_bytes(reliability, reliability_reference,
                                                                           copy_project):
    """One run on an empty numba cache with two cores, killed with -9 at each point in turn: each
    kill is followed by the documented rerun (the same command), which the next point kills again;
    the last rerun ends. Each kill finds the state the one before left (a half-compiled cache,
    an incomplete job, a temporary file), and the bytes must still be the reference's: this is
    also the cold-cache, two-core comparison (two jitter jobs compile into one empty cache)."""
    sums, _, base = reliability_reference
    work = copy_project(base, "kill_chain")
    cache = base / "kill_chain-cache"
    for point, ready in KILL_POINTS.items():
        _kill_when(reliability, work, cache, lambda: ready(work))
        if point == "during_write":
            assert _temporaries(work), "the kill left no temporary file: nothing was tested"
        assert reliability.checksums(work) != sums, f"the kill at {point} did not interrupt the run"
    reliability.run(work, cache, "--cores", "2")  # the documented rerun: the same command, nothing else
    assert reliability.checksums(work) == sums
    assert _temporaries(work) == []


#: one kind of damage per intermediate product (late in the DAG: the rerun stays short)
DAMAGE = {"tdi/single_off.nc": "truncate", "estimates/single_off_C3_14_hf.nc": "overwrite",
          "jitter/single_noise_only.nc": "flip_a_data_bit"}


def test_corrupt_products_are_named_made_again_and_end_byte_identical(reliability, reliability_reference, damage):
    """A truncated, a random-overwritten and a bit-flipped intermediate: the plain rerun names
    each in one line, makes it and everything downstream again, and ends with the clean bytes."""
    sums, cache, base = reliability_reference
    work = base / "corrupt"
    shutil.copytree(base / "reference", work, symlinks=True)  # products and Snakemake's records
    for name, kind in DAMAGE.items():
        getattr(damage, kind)(work / "results" / name)
    assert reliability.checksums(work) != sums
    res = subprocess.run(reliability.command("--cores", "2"), cwd=work, env=reliability.env(cache), capture_output=True, text=True,
                         timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]
    named = [line for line in res.stderr.splitlines() if line.startswith("tqpipe: ") and "is corrupt" in line]
    assert sorted(line.split()[1] for line in named) == sorted(f"results/{n}" for n in DAMAGE), named
    assert reliability.checksums(work) == sums
