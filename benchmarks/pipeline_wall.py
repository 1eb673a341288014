"""Wall time of whole DAGs against the targets, and against the code before a change.

Runs ``snakemake --cores CORES --configfile CONFIG...`` in a fresh copy of the workflow (Snakefile,
workflow/, config/, profiles/, benchmarks/configs/) for each run given, one after the other, and prints
each wall time, its target and their ratio, and the ratio of every run to the first (the
reference measured in the same session). With ``--baseline TREE`` (a checkout of the code before,
e.g. ``git archive HEAD~1 | tar -x -C /tmp/before``) every run is made twice, first with TREE's
workflow and ``PYTHONPATH=TREE/src``, then with this one, and the speedup is printed; with
``--rounds N`` the two alternate N times and the best of each is compared (the machine's speed
drifts by ±15 % within an hour, more than many changes). Never part of the test suite.

    .venv/bin/python benchmarks/pipeline_wall.py \\
        --run one_seed=config/monte_carlo.yaml+benchmarks/configs/one_seed.yaml \\
        --run twenty_seeds=config/monte_carlo_paper.yaml:900
    .venv/bin/python benchmarks/pipeline_wall.py --baseline /tmp/before \\
        --run reduced=config/ci.yaml

Each ``--run`` is ``NAME=CONFIG[+CONFIG...][:TARGET_SECONDS]`` (later configs deep-merge onto
earlier ones, as ``--configfile A B`` does; paths are relative to this checkout).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COPIED = ("Snakefile", "workflow", "config", "profiles", "benchmarks/configs")


def run(configs: list[str], cores: int, tree: Path = ROOT) -> float:
    """Wall seconds of one DAG from scratch in a temporary copy of ``tree``'s workflow."""
    with tempfile.TemporaryDirectory(prefix="tqpipe-wall-") as tmp:
        work = Path(tmp)
        for name in COPIED:
            src = tree / name
            if src.exists():
                (shutil.copytree if src.is_dir() else shutil.copy2)(src, work / name)
        extra = work / "extra"
        extra.mkdir()
        given = []
        for k, c in enumerate(configs):  # this checkout's configs, also for the baseline
            shutil.copy2(ROOT / c, extra / f"{k}_{Path(c).name}")
            given.append(str(extra / f"{k}_{Path(c).name}"))
        env = dict(os.environ, PYTHONPATH=str(tree / "src"))
        cmd = [sys.executable, "-m", "snakemake", "--cores", str(cores), "--quiet", "--configfile", *given]
        t0 = time.perf_counter()
        res = subprocess.run(cmd, cwd=work, capture_output=True, text=True, env=env)
        wall = time.perf_counter() - t0
        if res.returncode:
            raise SystemExit(f"{' '.join(cmd)} ({tree}) failed:\n{res.stderr[-3000:]}")
    return wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", action="append", required=True, help="NAME=CONFIG[+CONFIG...][:TARGET_SECONDS]")
    ap.add_argument("--cores", type=int, default=2)
    ap.add_argument("--baseline", type=Path, help="a checkout of the code before: each run is made with it first")
    ap.add_argument("--rounds", type=int, default=1, help="with --baseline: alternate before and after this many times")
    args = ap.parse_args()
    if args.rounds < 1:
        raise SystemExit(f"--rounds must be at least 1, got {args.rounds}")
    results = []
    for spec in args.run:
        name, rest = spec.split("=", 1)
        configs, _, target_text = rest.partition(":")
        target = float(target_text) if target_text else None
        befores, walls = [], []
        for _ in range(args.rounds if args.baseline else 1):
            if args.baseline:
                befores.append(run(configs.split("+"), args.cores, args.baseline.resolve()))
            walls.append(run(configs.split("+"), args.cores))
        wall = min(walls)
        results.append((name, wall, target))
        line = f"{name}: {wall:.0f} s wall" + (f", target {target:.0f} s, ratio {wall / target:.2f}" if target else "")
        if befores:
            line += (f"; before {min(befores):.0f} s, speedup {min(befores) / wall:.2f}x best against best"
                     f" (before {', '.join(f'{b:.1f}' for b in befores)} s; after {', '.join(f'{w:.1f}' for w in walls)} s)")
        print(line, flush=True)
    ref_name, ref_wall, _ = results[0]
    for name, wall, _ in results[1:]:
        print(f"{name} / {ref_name}: {wall / ref_wall:.2f}")


if __name__ == "__main__":
    main()
