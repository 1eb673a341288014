"""The run lock: one workflow run per results folder, released by the kernel when its holder dies.

Snakemake's own lock is off (``nolock`` in ``profiles/default``) because a killed run would leave
it behind and the next run would need ``--unlock``. This lock is an advisory ``flock`` on
``results/.lock``: the kernel drops it with the process, however it ends (kill -9 included), so a
plain rerun always gets it, while a second run started beside a live one is refused at once.
The holder writes its PID into the file, which is how the refusal names it.
"""

from __future__ import annotations

import fcntl
import logging
import os
from pathlib import Path

log = logging.getLogger(__name__)

#: the lock file under the results folder
LOCK_NAME = ".lock"

_held: dict[str, int] = {}  # resolved folder -> open descriptor, kept for the process's lifetime


class RunLocked(RuntimeError):
    """Another live run holds the results folder."""


def acquire(results: str | os.PathLike) -> Path:
    """Take the lock of ``results`` (created if needed) for the rest of this process; a second
    call in the same process is a no-op. Raises :class:`RunLocked`, naming the holder's PID, if
    another live process holds it."""
    folder = Path(results).resolve()
    if str(folder) in _held:
        return folder / LOCK_NAME
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK_NAME
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "unknown"
        os.close(fd)
        raise RunLocked(f"another run (PID {holder}) is using {results}/ in this folder: wait for it to "
                        "finish or stop it; a killed run releases the lock by itself") from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    _held[str(folder)] = fd
    log.info("run lock %s taken by PID %d", path, os.getpid())
    return path


def release(results: str | os.PathLike) -> None:
    """Drop the lock of ``results`` if this process holds it (the kernel does it at exit anyway)."""
    fd = _held.pop(str(Path(results).resolve()), None)
    if fd is not None:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)
