"""Benchmark: wall time and peak memory of the pipeline against data length.

Runs one reduced DAG (single MOSA mode, modulation off, C3_14, hf; X, Y, Z and C3_14 in
TDI) with ``snakemake --cores 2`` for 1 h, 6 h, 1 d and 3 d in fresh work directories, and
fits the exponent of wall time ~ duration^k between 6 h and 3 d (target: k <= 1.1, linear).

    .venv/bin/python benchmarks/scaling.py [--durations 3600 21600 86400 259200] [--work /tmp/tqpipe_scaling]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from summarize import read_benchmarks  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REDUCED = """duration: {duration}
tdi:
  channels: [X, Y, Z, C3_14_r1, C3_14_r2, C3_14_r3]
variants:
  modes: [single]
  modulations: ["off"]
  channels: [C3_14]
  bands: [hf]
  dws_bias_check: {{enabled: false}}
figures:
  noise_budget: {{variants: []}}
"""


def run(duration: float, work: str) -> tuple[float, float, dict[str, float]]:
    """(wall s, max job peak RSS MB, wall per rule) of the reduced DAG at ``duration``."""
    d = os.path.join(work, f"{int(duration)}s")
    shutil.rmtree(d, ignore_errors=True)
    os.makedirs(d)
    shutil.copy(os.path.join(ROOT, "Snakefile"), d)
    for sub in ("workflow", "config"):
        shutil.copytree(os.path.join(ROOT, sub), os.path.join(d, sub))
    with open(os.path.join(d, "scale.yaml"), "w", encoding="utf-8") as fh:
        fh.write(REDUCED.format(duration=float(duration)))
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "snakemake", "--cores", "2", "--configfile", "scale.yaml"],
                         cwd=d, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if res.returncode != 0:
        raise RuntimeError(f"snakemake failed at {duration} s:\n{res.stderr[-3000:]}")
    rows = read_benchmarks(os.path.join(d, "benchmarks", "out"))
    per_rule: dict[str, float] = {}
    for r in rows:
        per_rule[r["rule"]] = per_rule.get(r["rule"], 0.0) + r["s"]
    return wall, max(r["max_rss"] for r in rows), per_rule


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--durations", type=float, nargs="+", default=[3600.0, 21600.0, 86400.0, 259200.0])
    ap.add_argument("--work", default="/tmp/tqpipe_scaling")
    args = ap.parse_args(argv)
    results = {}
    print(f"{'duration':>10s} {'wall [s]':>9s} {'peak RSS [MB]':>14s}  wall per rule [s]")
    for dur in args.durations:
        wall, rss, per_rule = run(dur, args.work)
        results[dur] = (wall, rss)
        rules = ", ".join(f"{k} {v:.1f}" for k, v in sorted(per_rule.items(), key=lambda kv: -kv[1]))
        print(f"{dur / 3600:9.0f}h {wall:9.1f} {rss:14.0f}  {rules}", flush=True)
    fit = [d for d in args.durations if 21600.0 <= d <= 259200.0]
    if len(fit) >= 2:
        x = np.log([d for d in fit])
        k_wall = np.polyfit(x, np.log([results[d][0] for d in fit]), 1)[0]
        k_rss = np.polyfit(x, np.log([results[d][1] for d in fit]), 1)[0]
        print(f"exponent wall ~ duration^k between 6 h and 3 d: k = {k_wall:.3f} (target <= 1.1: "
              f"{'PASS' if k_wall <= 1.1 else 'FAIL'}); peak memory: k = {k_rss:.3f}")
        return 0 if k_wall <= 1.1 else 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
