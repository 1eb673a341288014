"""The job's allocator setting: large freed blocks come back from the heap, not from fresh mappings."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys

import pytest

from tqpipe.dag import allocator

#: in a fresh process: where glibc puts a 40 MB array (mallinfo2: bytes in mmapped blocks, in the heap)
PROBE = """
import ctypes, json, sys
from tqpipe.dag.allocator import reuse_freed_memory
class Info(ctypes.Structure):
    _fields_ = [(n, ctypes.c_size_t) for n in ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks",
                                               "fsmblks", "uordblks", "fordblks", "keepcost")]
libc = ctypes.CDLL("libc.so.6")
libc.mallinfo2.restype = Info
applied = reuse_freed_memory() if sys.argv[1] == "reuse" else None
import numpy as np
a = np.ones(5_000_000)  # 40 MB: above glibc's largest dynamic mmap threshold (32 MB)
held = libc.mallinfo2()
del a
freed = libc.mallinfo2()
print(json.dumps({"applied": applied, "mmapped": held.hblkhd, "heap_used": held.uordblks,
                  "heap_free_after": freed.fordblks}))
"""

glibc = pytest.mark.skipif(platform.libc_ver()[0] != "glibc" or sys.platform != "linux", reason="glibc's mallopt")


def _probe(mode: str, **env: str) -> dict:
    out = subprocess.run([sys.executable, "-c", PROBE, mode], capture_output=True, text=True, check=True,
                         env={**os.environ, **env})
    return json.loads(out.stdout)


@glibc
def test_large_arrays_come_from_the_heap_and_stay_there_when_freed() -> None:
    default, reused = _probe("default"), _probe("reuse")
    assert default["mmapped"] >= 40e6  # glibc's own behaviour: a fresh mapping, unmapped on free
    assert reused["applied"] is True
    assert reused["mmapped"] < 1e6 and reused["heap_used"] >= 40e6
    assert reused["heap_free_after"] >= 40e6  # kept for the next array, not trimmed


@glibc
def test_the_variable_restores_the_c_library_defaults() -> None:
    out = _probe("reuse", TQPIPE_MALLOC="default")
    assert out["applied"] is False and out["mmapped"] >= 40e6


def test_a_bad_setting_names_the_variable(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("TQPIPE_MALLOC", "huge")
    with pytest.raises(ValueError, match="TQPIPE_MALLOC"):
        allocator.reuse_freed_memory()
    monkeypatch.setenv("TQPIPE_MALLOC", "reuse")
    with pytest.raises(ValueError, match="threshold"):
        allocator.reuse_freed_memory(0)
