"""Glue for Snakemake ``script:`` adapters: send the log to the rule's ``log:`` file."""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import traceback
from collections.abc import Callable
from typing import Any

from .steps import step, to_stream


def run_script(main: Callable[[Any], None], snakemake: Any) -> None:
    """Run ``main(snakemake)`` with stdout/stderr redirected to the rule's log file."""
    log = snakemake.log[0] if len(snakemake.log) else None
    if log is None:
        main(snakemake)
        return
    with open(log, "w") as handle, contextlib.redirect_stdout(handle), contextlib.redirect_stderr(handle):
        handler = to_stream(handle)  # the library's step lines, with their timing
        try:
            with step(logging.getLogger("tqpipe.job"), f"rule {snakemake.rule}"):
                main(snakemake)
        except BaseException:
            traceback.print_exc(file=handle)
            raise
        finally:
            logging.getLogger("tqpipe").removeHandler(handler)
    # keep the failure visible on the console too
    sys.stdout.flush()


#: thread-count variables of the BLAS/OpenMP libraries numpy and scipy may use
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "VECLIB_MAXIMUM_THREADS",
                    "NUMEXPR_NUM_THREADS")


def single_threaded_jobs() -> None:
    """Make the jobs the workflow starts single-threaded in BLAS (unless the user set otherwise).

    Rules declare no ``threads:``, Snakemake runs ``--cores`` jobs side by side, and a
    multithreaded BLAS in each oversubscribed the cores (measured: a 48x48 covariance product
    from 0.04 s to 4 s). Script jobs inherit the environment of the Snakemake process.
    """
    for var in THREAD_VARIABLES:
        os.environ.setdefault(var, "1")
