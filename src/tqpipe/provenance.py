"""Provenance that tracks the code: a hash of the library source that made a product.

``tqpipe_version`` alone does not change when a module is edited; :func:`source_hash` does.
It is stored beside ``tqpipe_version`` in every netCDF product (``tqpipe_source_hash``) and
passed to every rule of the workflow as a parameter, so that Snakemake's ``params`` rerun
trigger reruns the rules when the library changes.
"""

from __future__ import annotations

import functools
import hashlib
import logging
from pathlib import Path

log = logging.getLogger(__name__)

#: files of the package that can change a product: code, schema, catalogue
SOURCE_SUFFIXES = (".py", ".yaml")


def source_files(root: Path | None = None) -> list[Path]:
    """The package's source files, sorted by their path relative to the package."""
    root = Path(__file__).resolve().parent if root is None else Path(root)
    files = [p for p in root.rglob("*") if p.is_file() and p.suffix in SOURCE_SUFFIXES
             and "__pycache__" not in p.parts]
    return sorted(files, key=lambda p: p.relative_to(root).as_posix())


def hash_tree(root: Path) -> str:
    """SHA-256 over (relative path, size, bytes) of every source file under ``root``."""
    h = hashlib.sha256()
    for p in source_files(root):
        data = p.read_bytes()
        # path and length delimit each file: moving bytes between files changes the hash
        h.update(f"{p.relative_to(root).as_posix()}\0{len(data)}\0".encode())
        h.update(data)
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def source_hash() -> str:
    """Hash of the installed ``tqpipe`` source (computed once per process)."""
    digest = hash_tree(Path(__file__).resolve().parent)
    log.debug("tqpipe source hash %s", digest)
    return digest


def provenance_line() -> str:
    """``tqpipe <version>, source sha256 <hash>``: the text form for non-netCDF products."""
    from . import __version__

    return f"tqpipe {__version__}, source sha256 {source_hash()}"


def markdown_footer() -> str:
    """An HTML comment (invisible when rendered) closing a Markdown product."""
    return f"\n<!-- {provenance_line()} -->\n"
