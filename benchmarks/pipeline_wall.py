"""Wall time of whole DAGs against the targets: one Monte Carlo seed, N seeds, the reproduction.

Runs ``snakemake --cores CORES --configfile CONFIG...`` in a fresh copy of the workflow (Snakefile,
workflow/, config/, profiles/, benchmarks/configs/) for each run given, one after the other, and prints
each wall time, its target and their ratio, and the ratio of every run to the first (the
reference measured in the same session). Never part of the test suite.

    .venv/bin/python benchmarks/pipeline_wall.py \\
        --run one_seed=config/monte_carlo.yaml+benchmarks/configs/one_seed.yaml \\
        --run twenty_seeds=config/monte_carlo.yaml:1800

Each ``--run`` is ``NAME=CONFIG[+CONFIG...][:TARGET_SECONDS]`` (later configs deep-merge onto
earlier ones, as ``--configfile A B`` does).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COPIED = ("Snakefile", "workflow", "config", "profiles", "benchmarks/configs")


def run(configs: list[str], cores: int) -> float:
    """Wall seconds of one DAG from scratch in a temporary copy of the workflow."""
    with tempfile.TemporaryDirectory(prefix="tqpipe-wall-") as tmp:
        work = Path(tmp)
        for name in COPIED:
            src = ROOT / name
            (shutil.copytree if src.is_dir() else shutil.copy2)(src, work / name)
        cmd = [sys.executable, "-m", "snakemake", "--cores", str(cores), "--quiet", "--configfile", *configs]
        t0 = time.perf_counter()
        res = subprocess.run(cmd, cwd=work, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if res.returncode:
            raise SystemExit(f"{' '.join(cmd)} failed:\n{res.stderr[-3000:]}")
    return wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", action="append", required=True, help="NAME=CONFIG[+CONFIG...][:TARGET_SECONDS]")
    ap.add_argument("--cores", type=int, default=2)
    args = ap.parse_args()
    results = []
    for spec in args.run:
        name, rest = spec.split("=", 1)
        configs, _, target_text = rest.partition(":")
        target = float(target_text) if target_text else None
        wall = run(configs.split("+"), args.cores)
        results.append((name, wall, target))
        print(f"{name}: {wall:.0f} s wall" + (f", target {target:.0f} s, ratio {wall / target:.2f}" if target else ""),
              flush=True)
    ref_name, ref_wall, _ = results[0]
    for name, wall, _ in results[1:]:
        print(f"{name} / {ref_name}: {wall / ref_wall:.2f}")


if __name__ == "__main__":
    main()
