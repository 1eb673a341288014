"""What one estimate job computes once for all its null channels.

An estimate job (:func:`tqpipe.stages.run_estimates`) fits one variant's null channels one
after the other, on the same input files, configuration and DWS bias. Much of a channel's work
does not depend on which null channel it is: the angle sets and their phasemeter filtering,
the true TTL and the data in X, Y, Z, their ASDs and requirement curves, the bound's
co-spectra. The job keeps one dict; each such value is stored in it under a key of what it
depends on besides the job's fixed inputs, so the next channel takes it instead of computing
it again, and every product keeps the bits a job of its channel alone writes.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Hashable, Mapping
from typing import Any, TypeVar

import numpy as np

log = logging.getLogger(__name__)

T = TypeVar("T")


def once(shared: dict | None, key: Hashable, make: Callable[[], T]) -> T:
    """``make()``, kept in ``shared`` under ``key`` for the job's other null channels
    (``shared`` None: computed and not kept)."""
    if shared is None:
        return make()
    if key not in shared:
        shared[key] = make()
    else:
        log.debug("reused %s", key[0] if isinstance(key, tuple) and key else key)
    return shared[key]


def window_key(window: Mapping[str, tuple[Any, slice]]) -> tuple:
    """The ranges of (values, slice) series, the part of a key that fixes the common time range
    :func:`tqpipe.estimation.subtract.align` cuts them to (their lengths and slices, not their values)."""
    return tuple(sorted((name, np.shape(v)[-1], sl.start, sl.stop, sl.step) for name, (v, sl) in window.items()))
