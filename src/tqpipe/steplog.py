"""Step logging: one line per step of a stage, with its wall time, in the rule's log."""

from __future__ import annotations

import contextlib
import functools
import logging
import time
from collections.abc import Callable, Iterator
from typing import Any, TextIO

FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"


@contextlib.contextmanager
def step(log: logging.Logger, what: str) -> Iterator[None]:
    """Log ``what`` when it starts and its wall time when it ends (or fails)."""
    log.info("%s ...", what)
    start = time.perf_counter()
    try:
        yield
    except BaseException:
        log.error("%s failed after %.2f s", what, time.perf_counter() - start)
        raise
    log.info("%s done in %.2f s", what, time.perf_counter() - start)


def logged(what: str) -> Callable:
    """Decorator: the whole function as one :func:`step` of its module's logger."""
    def wrap(func: Callable) -> Callable:
        log = logging.getLogger(func.__module__)

        @functools.wraps(func)
        def inner(*args: Any, **kwargs: Any) -> Any:
            with step(log, what):
                return func(*args, **kwargs)
        return inner
    return wrap


def to_stream(stream: TextIO, level: int = logging.INFO) -> logging.Handler:
    """Send the ``tqpipe`` loggers' records to ``stream`` (a rule's log file, the terminal)."""
    handler = logging.StreamHandler(stream)
    handler.setFormatter(logging.Formatter(FORMAT))
    root = logging.getLogger("tqpipe")
    root.addHandler(handler)
    root.setLevel(level)
    return handler
