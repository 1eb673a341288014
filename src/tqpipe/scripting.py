"""Glue for Snakemake ``script:`` adapters: send the log to the rule's ``log:`` file."""

from __future__ import annotations

import contextlib
import logging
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
