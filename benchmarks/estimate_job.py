"""Wall time and peak memory of one estimate job, this code against the code before, side by side.

An estimate job is most of every DAG's time. This runs one (every band of each ``--channel``,
one after the other, as the ``estimate`` rule does for a variant; ``--per-channel``: one job
per channel, as the DAG before the variant job did) outside Snakemake on the inputs an earlier run left in ``WORK/results``
(orbits, jitter, noise-only jitter, measurements, TDI), under ``/usr/bin/time -v``, first with
the code before (``--baseline TREE``: ``PYTHONPATH=TREE/src``) and then with this checkout,
alternating for ``--rounds`` rounds, and prints each wall time and peak RSS, and the ratio of
the best times. The products of the last round of each are compared with
``compare_products.py``'s checks (every variable that differs, by how much, and the
estimates in Fisher σ). Never part of the test suite.

    # inputs first: the stages before the estimate, e.g. one day of single/off
    snakemake --cores 2 --configfile day.yaml results/tdi/single_off.nc results/jitter/single_noise_only.nc
    git archive HEAD~1 | tar -x -C /tmp/before
    .venv/bin/python benchmarks/estimate_job.py --work WORK --baseline /tmp/before \\
        --config WORK/config/config.yaml WORK/day.yaml --channel C3_14
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Callable

sys.path.insert(0, os.path.dirname(__file__))
from compare_products import ALWAYS_IGNORED, compare_estimates, compare_netcdf  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

#: runs the estimate stage as the rule's script does, on WORK's inputs (argv: work, variant, channel, out, configs)
JOB = """
import os, sys
from tqpipe import stages
from tqpipe.config import load_config
from tqpipe.dag import params
try:  # as the rule's adapter does (tqpipe.dag.scripting.run_script); a tree before it has no allocator module
    from tqpipe.dag.allocator import reuse_freed_memory
except ImportError:
    pass
else:
    reuse_freed_memory()
work, variant, channel, out, *configs = sys.argv[1:]
cfg = load_config(*configs)
mode = variant.split("_")[0]
os.chdir(work)
inputs = {"orbits": "results/orbits.nc", "jitter": f"results/jitter/{variant}.nc",
          "measurements": f"results/measurements/{variant}.nc", "tdi": f"results/tdi/{variant}.nc",
          "noise_only": f"results/jitter/{mode}_noise_only.nc"}
outputs = {c: {b: os.path.join(out, f"{c}_{b}.nc") for b in cfg["variants"]["bands"]} for c in channel.split(",")}
if hasattr(stages, "run_estimates"):  # a tree before it has one channel per job
    stages.run_estimates(params.estimate_params(cfg), inputs, outputs)
else:
    for c, per_band in outputs.items():
        stages.run_estimate(params.estimate_params(cfg), inputs, c, per_band)
"""


def run_jobs(src: Path, args: argparse.Namespace, out: Path, per_channel: bool) -> tuple[float, float]:
    """(summed wall s, largest peak RSS GB) of the estimate jobs of ``args.channel`` with the
    package at ``src``: one job per channel (``per_channel``, the DAG before the variant job) or
    one job of them all."""
    groups = [[c] for c in args.channel] if per_channel else [args.channel]
    runs = [run_job(src, args, out, ",".join(g)) for g in groups]
    return sum(w for w, _ in runs), max(r for _, r in runs)


def run_job(src: Path, args: argparse.Namespace, out: Path, channels: str) -> tuple[float, float]:
    """(wall s, peak RSS GB) of one estimate job with the package at ``src``."""
    configs = [str(Path(c).resolve()) for c in args.config]
    return timed_python(src, JOB, [str(args.work), args.variant, channels, str(out), *configs])


def timed_python(src: Path, code: str, argv: list[str]) -> tuple[float, float]:
    """(wall s, peak RSS GB) of ``python -c code *argv`` with the package at ``src``, under
    ``/usr/bin/time -v`` (a sampling profiler misses the peaks)."""
    env = {**os.environ, "PYTHONPATH": str(src), "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
           "MKL_NUM_THREADS": "1"}  # as Snakemake sets them for a one-thread rule
    res = subprocess.run(["/usr/bin/time", "-v", sys.executable, "-c", code, *argv], env=env,
                         capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"the job with {src} failed:\n{res.stderr[-3000:]}")
    wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): (\S+)", res.stderr).group(1)
    seconds = sum(float(x) * 60**k for k, x in enumerate(reversed(wall.split(":"))))
    rss = float(re.search(r"Maximum resident set size \(kbytes\): (\d+)", res.stderr).group(1)) / 1e6
    return seconds, rss


def compare(before: Path, after: Path) -> None:
    """How the products of the two trees differ (:mod:`compare_products`): every variable that
    is not bit-identical, and the estimates' largest difference in Fisher σ."""
    for path in sorted(before.glob("*.nc")):
        diffs = compare_netcdf(path, after / path.name, set(ALWAYS_IGNORED) | {"tqpipe_content_sha256"})
        worst = compare_estimates(path, after / path.name, sigma=float("inf"))[1]
        print(f"  {path.name}: {len(diffs)} difference(s); estimates "
              + ", ".join(f"{k} {v:.2g} Fisher sigma" for k, v in worst.items()))
        for line in diffs:
            print("    " + line.split(": ", 1)[1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", type=Path, required=True, help="a run's directory whose results/ holds the inputs")
    ap.add_argument("--config", nargs="+", required=True, help="the config files of that run, in merge order")
    ap.add_argument("--channel", nargs="+", default=["C3_14"],
                    help="null channels of the variant: one job of them all with both trees "
                         "(--per-channel: one job per channel with both, as the DAG before the variant job ran them)")
    ap.add_argument("--per-channel", action="store_true")
    ap.add_argument("--variant", default="single_off")
    ap.add_argument("--baseline", type=Path, help="a checkout of the code before (its src/ is used)")
    ap.add_argument("--rounds", type=int, default=1)
    args = ap.parse_args()
    args.work = args.work.resolve()
    side_by_side(args.baseline, args.rounds, "tqpipe-estimate-",
                 lambda name, src, out: run_jobs(src, args, out, per_channel=args.per_channel))


def side_by_side(baseline: Path | None, rounds: int, prefix: str,
                 run: Callable[[str, Path, Path], tuple[float, float]]) -> None:
    """``run(name, src, out) -> (wall s, peak RSS GB)`` with ``baseline``'s tree ("before") and
    this checkout ("this"), alternating for ``rounds`` rounds, each writing into its own ``out``;
    prints every round, the ratio of the best times and how the last products differ."""
    trees = ([("before", baseline.resolve() / "src")] if baseline else []) + [("this", ROOT / "src")]
    best: dict[str, tuple[float, float]] = {}
    with tempfile.TemporaryDirectory(prefix=prefix) as tmp:
        for r in range(rounds):
            for name, src in trees:
                out = Path(tmp) / name
                out.mkdir(exist_ok=True)
                wall, rss = run(name, src, out)
                print(f"round {r + 1} {name}: {wall:.1f} s, peak RSS {rss:.2f} GB", flush=True)
                best[name] = min(best.get(name, (wall, rss)), (wall, rss))
        if baseline:
            print(f"best: before {best['before'][0]:.1f} s ({best['before'][1]:.2f} GB), this "
                  f"{best['this'][0]:.1f} s ({best['this'][1]:.2f} GB): {best['before'][0] / best['this'][0]:.2f}x")
            compare(Path(tmp) / "before", Path(tmp) / "this")


if __name__ == "__main__":
    main()
