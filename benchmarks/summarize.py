"""Summarise Snakemake benchmark files of a run into ``results/benchmarks.md``.

Every rule writes ``benchmarks/out/...tsv`` (wall ``s``, ``cpu_time``, ``max_rss`` in MB).
This script groups them by rule, takes the run's wall time from its Snakemake log (first to
last timestamp), and checks the paper-scale budgets: whole run <= 15 min on 2 cores, no job
above 4 GB peak resident memory.

    .venv/bin/python benchmarks/summarize.py [--bench benchmarks/out] [--log .snakemake/log/<run>.log]
                                             [--out results/benchmarks.md]
"""

from __future__ import annotations

import argparse
import csv
import glob
import os
import re
import sys
from datetime import datetime

WALL_BUDGET_S = 15 * 60
RSS_BUDGET_MB = 4000.0
STAMP = re.compile(r"^\[(\w{3} \w{3} +\d+ \d\d:\d\d:\d\d \d{4})\]", re.M)


def read_benchmarks(root: str, exclude: tuple[str, ...] = ("sweeps",)) -> list[dict]:
    """One record per benchmark file: rule (directory or file stem), job, s, cpu_time, max_rss."""
    rows = []
    for path in sorted(glob.glob(os.path.join(root, "**", "*.tsv"), recursive=True)):
        rel = os.path.relpath(path, root)
        parts = rel.split(os.sep)
        if parts[0] in exclude:
            continue
        with open(path, encoding="utf-8") as fh:
            recs = list(csv.DictReader(fh, delimiter="\t"))
        if not recs:
            continue
        r = recs[-1]
        rule = parts[0][:-4] if len(parts) == 1 else parts[0]
        rows.append({"rule": rule, "job": rel[:-4], "s": float(r["s"]), "cpu_time": float(r["cpu_time"]),
                     "max_rss": float(r["max_rss"]) if r["max_rss"] not in ("", "NA", "-") else 0.0})
    return rows


def run_wall_time(log: str) -> float:
    """Seconds between the first and last timestamp of a Snakemake log."""
    with open(log, encoding="utf-8") as fh:
        stamps = [datetime.strptime(" ".join(s.split()), "%a %b %d %H:%M:%S %Y") for s in STAMP.findall(fh.read())]
    if len(stamps) < 2:
        raise ValueError(f"{log}: fewer than two timestamps; is it a Snakemake log?")
    return (max(stamps) - min(stamps)).total_seconds()


def latest_log(directory: str = ".snakemake/log") -> str | None:
    logs = sorted(glob.glob(os.path.join(directory, "*.snakemake.log")))
    return logs[-1] if logs else None


def markdown(rows: list[dict], wall: float | None, title: str) -> str:
    rules: dict[str, list[dict]] = {}
    for r in rows:
        rules.setdefault(r["rule"], []).append(r)
    total_cpu = sum(r["cpu_time"] for r in rows)
    total_s = sum(r["s"] for r in rows)
    peak = max(rows, key=lambda r: r["max_rss"])
    lines = [f"# {title}", "",
             "Measured from Snakemake's `benchmark:` files (`benchmarks/out/`); regenerate with "
             "`python benchmarks/summarize.py`.", "",
             "| stage | jobs | wall sum [s] | wall max [s] | CPU sum [s] | peak RSS max [MB] |",
             "|---|---|---|---|---|---|"]
    for rule, rs in sorted(rules.items(), key=lambda kv: -sum(r["s"] for r in kv[1])):
        lines.append(f"| {rule} | {len(rs)} | {sum(r['s'] for r in rs):.1f} | {max(r['s'] for r in rs):.1f} | "
                     f"{sum(r['cpu_time'] for r in rs):.1f} | {max(r['max_rss'] for r in rs):.0f} |")
    lines += ["", f"- jobs: {len(rows)}; summed job wall time {total_s:.0f} s, CPU time {total_cpu:.0f} s",
              f"- largest peak resident memory: {peak['max_rss']:.0f} MB (`{peak['job']}`); budget "
              f"{RSS_BUDGET_MB:.0f} MB: {'PASS' if peak['max_rss'] <= RSS_BUDGET_MB else 'FAIL'}"]
    if wall is not None:
        lines.append(f"- whole run (Snakemake log, first to last timestamp): {wall:.0f} s = {wall / 60:.1f} min; "
                     f"budget {WALL_BUDGET_S / 60:.0f} min: {'PASS' if wall <= WALL_BUDGET_S else 'FAIL'}")
    lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bench", default="benchmarks/out")
    ap.add_argument("--log", default=None, help="Snakemake log of the run (default: the newest)")
    ap.add_argument("--out", default="results/benchmarks.md")
    ap.add_argument("--title", default="Paper-scale reproduction: time and memory per stage")
    ap.add_argument("--include-sweeps", action="store_true")
    args = ap.parse_args(argv)
    rows = read_benchmarks(args.bench, exclude=() if args.include_sweeps else ("sweeps",))
    if not rows:
        print(f"no benchmark files under {args.bench}", file=sys.stderr)
        return 1
    log = args.log or latest_log()
    wall = run_wall_time(log) if log else None
    text = markdown(rows, wall, args.title)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    tmp = args.out + ".tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
    os.replace(tmp, args.out)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
