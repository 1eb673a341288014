"""The job's memory allocator: freed blocks stay in the process for the next array.

A pipeline job allocates and frees whole-record arrays (a few MB to a few hundred MB) hundreds
of times: band-passed copies, Fourier coefficients, products of the estimators. glibc's
``malloc`` serves every block above its mmap threshold (adjusted on the fly, at most 32 MB on
64-bit) from a fresh mapping and unmaps it on ``free``, so the kernel zero-fills every page of
every such temporary again on first touch. In a one-day estimate job that was about 600 000
page faults and a quarter of the wall time spent in the kernel.

:func:`reuse_freed_memory` raises the mmap and trim thresholds (``mallopt``) so that these
blocks come from the heap and freed ones are reused. The numbers do not move (an allocation
does not change what is computed, and the products stay byte-identical); the peak RSS stays
what it was to ~1 %, since the peak is set by the arrays alive at once, not by the ones freed.
``TQPIPE_MALLOC=default`` leaves glibc's own behaviour; on a C library other than glibc nothing
changes.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging
import os
import platform

log = logging.getLogger(__name__)

#: ``mallopt`` parameters (glibc's malloc.h)
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
#: bytes: blocks up to this size come from the heap, and freed memory at the heap's top is kept
#: up to it (the largest value ``mallopt`` takes, a C int)
KEEP_BYTES = 2**31 - 1
ENV = "TQPIPE_MALLOC"


def reuse_freed_memory(threshold: int = KEEP_BYTES) -> bool:
    """Keep freed blocks up to ``threshold`` bytes in the process for reuse; True when applied
    (glibc, ``TQPIPE_MALLOC`` not ``default``)."""
    choice = os.environ.get(ENV, "reuse").strip().lower()
    if choice not in ("reuse", "default"):
        raise ValueError(f"{ENV} must be 'reuse' or 'default', got {os.environ[ENV]!r}")
    if choice == "default" or platform.libc_ver()[0] != "glibc":
        log.debug("allocator: the C library's defaults (%s=%s, libc %s)", ENV, choice, platform.libc_ver()[0])
        return False
    if not 0 < int(threshold) <= KEEP_BYTES:
        raise ValueError(f"threshold must be in (0, {KEEP_BYTES}] bytes, got {threshold!r}")
    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
    applied = all(libc.mallopt(ctypes.c_int(param), ctypes.c_int(int(threshold))) == 1
                  for param in (M_MMAP_THRESHOLD, M_TRIM_THRESHOLD))
    log.debug("allocator: freed blocks up to %d bytes kept for reuse: %s", threshold, applied)
    return applied
