"""One line per error: what a user reads when a stage fails (the CLI's and the workflow scripts')."""

from __future__ import annotations

import errno
import os

#: set to 1 to get the full traceback on the console instead of the one line
DEBUG_VARIABLE = "TQPIPE_DEBUG"

_NAMED = {errno.ENOSPC: "no space left on device", errno.EROFS: "read-only file system"}


def error_line(stage: str, exc: BaseException) -> str:
    """``tqpipe STAGE: error: …`` for ``exc``: an OSError names its cause and file ("no space
    left on device writing results/x.nc", "Permission denied: results/x.nc"); anything else
    gives its message on one line."""
    if isinstance(exc, OSError) and exc.errno is not None:
        what = _NAMED.get(exc.errno, exc.strerror or os.strerror(exc.errno))
        where = f" writing {exc.filename}" if exc.filename and exc.errno in (errno.ENOSPC, errno.EROFS) else \
            (f": {exc.filename}" if exc.filename else "")
        return f"tqpipe {stage}: error: {what}{where}"
    text = " ".join(str(exc).split()) or type(exc).__name__
    return f"tqpipe {stage}: error: {text}"


def debugging() -> bool:
    """True when :data:`DEBUG_VARIABLE` asks for tracebacks."""
    return os.environ.get(DEBUG_VARIABLE, "") not in ("", "0")
