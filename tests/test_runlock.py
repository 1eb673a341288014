"""The run lock: a second run in the same results folder is refused at once, naming the first's
PID; the kernel releases the lock when its holder dies (kill -9 needs no --unlock)."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from tqpipe.dag import runlock

HOLD = "import sys, time; from tqpipe.dag import runlock; runlock.acquire(sys.argv[1]); print('held', flush=True); time.sleep(600)"


def _holder(results: Path) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(results)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "held"
    return proc


def test_a_second_holder_is_refused_until_the_first_is_killed(tmp_path):
    results = tmp_path / "results"
    proc = _holder(results)
    try:
        with pytest.raises(runlock.RunLocked, match=rf"another run \(PID {proc.pid}\) is using"):
            runlock.acquire(results)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    path = runlock.acquire(results)  # the kernel dropped the dead holder's lock
    try:
        assert path.read_text().strip() == str(os.getpid())
        assert runlock.acquire(results) == path  # the holder may ask again
    finally:
        runlock.release(results)


def test_snakemake_beside_a_live_run_stops_in_one_line_and_touches_nothing(workdir, snakemake):
    work = workdir("work")
    stale = work / "results" / ".orbits.nc.abcd1234.tmp"  # what a live run may be writing
    stale.parent.mkdir()
    stale.write_bytes(b"in flight")
    args = ("--cores", "1", "--configfile", "config/ci.yaml", "--", "results/orbits.nc")
    proc = _holder(work / "results")
    try:
        res = snakemake(work, *args, timeout=120)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    last = res.stderr.strip().splitlines()[-1]
    assert res.returncode != 0, res.stderr[-2000:]
    assert last.startswith(f"tqpipe: error: another run (PID {proc.pid}) is using results/"), res.stderr[-2000:]
    assert "Traceback" not in res.stderr
    # refused before the first job: Snakemake announced no job (it prints "localrule orbits:" when one starts)
    assert not re.search(r"^(local)?rule \w+:", res.stdout + res.stderr, flags=re.M), res.stderr[-2000:]
    assert stale.exists() and not (work / "results" / "orbits.nc").exists()
    # the holder is gone: the same command runs (and, holding the lock, clears the stale temporary)
    res = snakemake(work, *args, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    assert re.search(r"^localrule orbits:", res.stdout + res.stderr, flags=re.M)  # the check above can fail
    assert (work / "results" / "orbits.nc").exists() and not stale.exists()
