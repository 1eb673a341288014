"""Glue for Snakemake ``script:`` adapters: the log goes to the rule's ``log:`` file, and a failure
ends in one line on the console."""

from __future__ import annotations

import contextlib
import logging
import sys
import traceback
from collections.abc import Callable
from typing import Any

from .errors import DEBUG_VARIABLE, debugging, error_line
from .allocator import reuse_freed_memory
from ..steplog import step, to_stream


def run_script(main: Callable[[Any], None], snakemake: Any, keep_freed_memory: bool = False) -> None:
    """Run ``main(snakemake)`` with stdout/stderr redirected to the rule's log file.

    A failure prints ``tqpipe RULE: error: …`` (and where the traceback is) as the last line on
    the console and exits with status 1; the traceback goes to the log. With ``TQPIPE_DEBUG=1``
    the exception propagates with its traceback instead. ``keep_freed_memory``: the job reuses
    its freed arrays (:func:`tqpipe.dag.allocator.reuse_freed_memory`), for the stages that
    allocate whole-record temporaries by the hundred (measured: it slows the figure jobs)."""
    log = snakemake.log[0] if len(snakemake.log) else None
    try:
        if keep_freed_memory:
            reuse_freed_memory()
        if log is None:
            main(snakemake)
        else:
            _logged(main, snakemake, log)
    except Exception as exc:
        if debugging():
            raise
        where = f" (traceback in {log})" if log else f" ({DEBUG_VARIABLE}=1 for the traceback)"
        print(error_line(snakemake.rule, exc) + where, file=sys.stderr, flush=True)
        sys.exit(1)


def _logged(main: Callable[[Any], None], snakemake: Any, log: str) -> None:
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
    sys.stdout.flush()
