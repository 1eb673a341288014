"""Wall time and peak memory of the noise-budget job, this code against the code before, side by side.

The noise budget runs the instrument and TDI once per case (every noise source alone, TTL, the
ranging bias, all of them together). This runs it outside Snakemake on the orbits and jitter an
earlier run left in ``WORK/results``, under ``/usr/bin/time -v``, first with the code before
(``--baseline TREE``: ``PYTHONPATH=TREE/src``) and then with this checkout, alternating for
``--rounds`` rounds, prints each wall time and peak RSS and the ratio of the best times, and
compares the budget products of the last round (every variable that is not bit-identical).
Never part of the test suite.

    snakemake --cores 2 --configfile config/ci.yaml results/jitter/single_off.nc
    git archive HEAD~1 | tar -x -C /tmp/before
    .venv/bin/python benchmarks/budget_job.py --work . --baseline /tmp/before --config config/config.yaml config/ci.yaml
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

sys.path.insert(0, os.path.dirname(__file__))
from estimate_job import side_by_side, timed_python  # noqa: E402

#: runs the budget stage as the rule's script does, on WORK's inputs (argv: work, variant, out, configs)
JOB = """
import os, sys
from tqpipe import stages
from tqpipe.config import load_config
from tqpipe.dag import params
from tqpipe.dag.allocator import reuse_freed_memory
reuse_freed_memory()  # as the rule's adapter does (tqpipe.dag.scripting.run_script)
work, variant, out, *configs = sys.argv[1:]
cfg = load_config(*configs)
os.chdir(work)
stages.run_noise_budget(params.budget_params(cfg), "results/orbits.nc", f"results/jitter/{variant}.nc",
                        os.path.join(out, f"{variant}.png"), out=os.path.join(out, f"{variant}.nc"),
                        dpi=cfg["figures"]["dpi"])
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", type=Path, required=True, help="a run's directory whose results/ holds the inputs")
    ap.add_argument("--config", nargs="+", required=True, help="the config files of that run, in merge order")
    ap.add_argument("--variant", default="single_off")
    ap.add_argument("--baseline", type=Path, help="a checkout of the code before (its src/ is used)")
    ap.add_argument("--rounds", type=int, default=1)
    args = ap.parse_args()
    work = str(args.work.resolve())
    configs = [str(Path(c).resolve()) for c in args.config]
    side_by_side(args.baseline, args.rounds, "tqpipe-budget-",
                 lambda name, src, out: timed_python(src, JOB, [work, args.variant, str(out), *configs]))


if __name__ == "__main__":
    main()
