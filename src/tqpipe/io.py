"""netCDF reading and writing under the project's data contract.

Every stage writes one :class:`xarray.Dataset` with :func:`write_dataset`:

* CF-style attributes: ``units`` and ``long_name`` on every variable and coordinate,
  global ``Conventions``, ``title``, ``source``, ``references``;
* provenance without timestamps: ``tqpipe_version``, ``tqpipe_source_hash`` (SHA-256 of
  the package source, :mod:`tqpipe.provenance`), ``params_hash`` (SHA-256 of the stage's
  parameters in canonical JSON), ``seed``;
* no NaN or inf in any numeric variable (the error names the stage and the variable);
* atomic: written to a temporary file in the target directory, then renamed, so an
  interrupted job leaves nothing half-written under the final name;
* integrity: every numeric variable carries HDF5's Fletcher-32 checksum, the global
  ``tqpipe_content_sha256`` is the SHA-256 of the variables (names, dimensions, dtypes, values,
  attributes; :func:`content_hash`) and ``tqpipe_input_hashes`` lists the content hashes of the
  products the stage read. :func:`verify_product` checks both; the workflow removes a product
  that fails before it builds the DAG (:func:`remove_corrupt_products`), so it is made again.

Readers call :func:`read_dataset` with what they need; any mismatch raises
:class:`DataContractError` naming the file and the problem.
"""

from __future__ import annotations

import errno
import glob
import hashlib
import json
import logging
import os
import re
import shutil
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from . import __version__
from .provenance import source_hash

log = logging.getLogger(__name__)

CONVENTIONS = "CF-1.8"
REFERENCES = (
    "Fang, Zhang, Wang, Zhang, Duan, Li, Lian, Zhao: Tilt-to-length noise subtraction with pointing "
    "jitters from closed-loop dynamics for TianQin; "
    "Hu et al. 2018 CQG 35 095008; Hartwig & Bayle 2021 PRD 103 123027"
)


class DataContractError(ValueError):
    """A product does not satisfy the data contract; the message names file and problem."""


def params_hash(params: Mapping[str, Any] | None) -> str:
    """SHA-256 of ``params`` serialised as canonical JSON (sorted keys, no whitespace)."""
    text = json.dumps(params or {}, sort_keys=True, separators=(",", ":"), default=_jsonable)
    return hashlib.sha256(text.encode()).hexdigest()


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"parameter value of type {type(obj).__name__} is not JSON-serialisable")


#: temporaries of :func:`atomic_target`: ``.{name}.{8 mkstemp characters}.tmp``
_TEMPORARY = re.compile(r"^\.(?P<name>.+)\.[a-z0-9_]{8}\.tmp$")


def stale_temporaries(root: str | os.PathLike) -> list[Path]:
    """Temporaries of :func:`atomic_target` under ``root`` (left by a killed write), sorted."""
    root = Path(root)
    if not root.is_dir():
        return []
    return sorted(p for p in root.rglob(".*.tmp") if p.is_file() and _TEMPORARY.match(p.name))


def remove_stale_temporaries(root: str | os.PathLike) -> list[Path]:
    """Delete what :func:`stale_temporaries` finds; returns the removed paths.

    Only safe when nothing is writing under ``root`` (the workflow calls it before its first
    job; a write in progress would lose its temporary and fail, never corrupt a product)."""
    removed = []
    for p in stale_temporaries(root):
        p.unlink(missing_ok=True)
        removed.append(p)
    if removed:
        log.info("removed %d stale temporary file(s) under %s", len(removed), root)
    return removed


def atomic_target(path: Path) -> str:
    """A temporary file beside ``path`` with the permissions a plain ``open`` would give.

    Temporaries of an earlier, killed write of the same ``path`` are removed first: only the
    job that makes ``path`` writes it, so they cannot belong to a write in progress."""
    for old in path.parent.glob(f".{glob.escape(path.name)}.*.tmp"):
        m = _TEMPORARY.match(old.name)
        if m and m["name"] == path.name:
            old.unlink(missing_ok=True)
            log.info("removed stale temporary %s", old)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    return tmp


def check_finite(ds: xr.Dataset, stage: str) -> None:
    """Raise if any numeric variable of ``ds`` holds NaN or inf."""
    for name, var in ds.variables.items():
        if np.issubdtype(var.dtype, np.number) and not np.all(np.isfinite(var.values)):
            bad = int(np.count_nonzero(~np.isfinite(var.values)))
            raise DataContractError(f"stage {stage!r}: variable {name!r} has {bad} NaN/inf values")


def write_dataset(
    ds: xr.Dataset,
    path: str | os.PathLike,
    *,
    stage: str,
    title: str,
    params: Mapping[str, Any] | None = None,
    seed: int | None = None,
    inputs: Iterable[xr.Dataset] = (),
) -> Path:
    """Validate ``ds`` and write it atomically to ``path`` (netCDF4); ``inputs``: the products the
    stage read, whose content hashes the written file records."""
    path = Path(path)
    for name, var in ds.variables.items():
        missing = [a for a in ("units", "long_name") if a not in var.attrs]
        if missing:
            raise DataContractError(f"stage {stage!r}: variable {name!r} lacks attribute(s) {missing}")
    check_finite(ds, stage)

    out = ds.copy()
    out.attrs.update(
        Conventions=CONVENTIONS,
        title=title,
        source=f"tqpipe {__version__}, stage {stage}",
        references=REFERENCES,
        tqpipe_version=__version__,
        tqpipe_source_hash=source_hash(),  # the version string does not change when a module is edited
        stage=stage,
        params_hash=params_hash(params),
        seed=-1 if seed is None else int(seed),
    )
    out.attrs[INPUT_HASHES] = "; ".join(f"{d.attrs.get('stage', '?')}:{d.attrs[CONTENT_HASH]}"
                                        for d in inputs if CONTENT_HASH in d.attrs)
    out.attrs[CONTENT_HASH] = content_hash(out)
    encoding = {}
    for name, var in out.variables.items():
        # vlen strings take no HDF5 filter; every numeric variable carries its checksum
        encoding[name] = {"dtype": str} if var.dtype.kind in "OU" else {"fletcher32": True}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = atomic_target(path)
    try:
        out.to_netcdf(tmp, engine="netcdf4", format="NETCDF4", encoding=encoding)
        os.replace(tmp, path)
    except BaseException as exc:
        # the HDF5 library reports a full disk as "NetCDF: HDF error": name it (before the
        # temporary is removed, which frees the space again)
        full = isinstance(exc, Exception) and not isinstance(exc, OSError) and _disk_full(path.parent)
        Path(tmp).unlink(missing_ok=True)
        if full:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path)) from exc
        raise
    return path


#: free bytes below which a failed write is reported as a full disk
DISK_FULL_BYTES = 1 << 20


def _disk_full(folder: Path) -> bool:
    try:
        return shutil.disk_usage(folder).free < DISK_FULL_BYTES
    except OSError:
        return False


def _check_dimensions(path: Path, ds: xr.Dataset, required: Mapping[str, Iterable[str]]) -> None:
    for name, dims in required.items():
        if name not in ds.variables:
            raise DataContractError(f"{path}: required variable {name!r} is missing")
        if tuple(ds[name].dims) != tuple(dims):
            raise DataContractError(
                f"{path}: variable {name!r} has dimensions {tuple(ds[name].dims)}, expected {tuple(dims)}")


def read_dataset(
    path: str | os.PathLike,
    *,
    required: Mapping[str, Iterable[str]] | None = None,
    units: Mapping[str, str] | None = None,
    fs: float | None = None,
    duration: float | None = None,
    rtol: float = 1e-9,
    unread: Iterable[str] = (),
) -> xr.Dataset:
    """Open ``path`` and check it; return the loaded Dataset.

    ``required`` maps variable name -> expected dimensions; ``units`` maps variable name ->
    expected ``units`` attribute; ``fs`` (Hz) and ``duration`` (s) are compared with the
    ``time`` coordinate. Any NaN or inf in a numeric variable is refused. ``unread``: variables
    the caller does not read, checked as ``required`` and ``units`` say but not loaded (their
    values neither kept in memory nor checked).
    """
    path = Path(path)
    if not path.exists():
        raise DataContractError(f"{path}: file does not exist")
    try:
        with xr.open_dataset(path, engine="netcdf4") as handle:
            _check_dimensions(path, handle, required or {})
            got_units = {name: handle[name].attrs.get("units") if name in handle.variables else None
                         for name in (units or {})}
            ds = handle.drop_vars([name for name in unread if name in handle.variables]).load()
    except OSError as exc:
        raise DataContractError(f"{path}: cannot be read as netCDF ({exc})") from exc
    # every numeric variable is passed on to the stage: refuse NaN/inf here, naming file and variable
    for name, var in ds.variables.items():
        if np.issubdtype(var.dtype, np.number):
            bad = ~np.isfinite(var.values)
            if bad.any():
                first = tuple(int(i) for i in np.unravel_index(int(np.argmax(bad)), bad.shape)) if bad.ndim else ()
                raise DataContractError(f"{path}: variable {name!r} has {int(bad.sum())} NaN/inf value(s) "
                                        f"(first at index {first} of dimensions {tuple(var.dims)})")
    for name, unit in (units or {}).items():
        if got_units[name] != unit:
            raise DataContractError(f"{path}: variable {name!r} has units {got_units[name]!r}, expected {unit!r}")
    if fs is not None or duration is not None:
        if "time" not in ds.coords:
            raise DataContractError(f"{path}: no 'time' coordinate")
        t = ds["time"].values
        if len(t) < 2:
            raise DataContractError(f"{path}: 'time' has fewer than two samples")
        got_fs = 1.0 / float(np.median(np.diff(t)))
        if fs is not None and not np.isclose(got_fs, fs, rtol=1e-6):
            raise DataContractError(
                f"{path}: sampling rate is {got_fs:.9g} Hz, expected {fs:.9g} Hz from the config")
        if duration is not None:
            got_duration = len(t) / got_fs
            if not np.isclose(got_duration, duration, rtol=rtol, atol=0.5 / got_fs):
                raise DataContractError(
                    f"{path}: duration is {got_duration:.9g} s, expected {duration:.9g} s from the config")
    return ds


#: global attribute: SHA-256 of the product's variables (:func:`content_hash`)
CONTENT_HASH = "tqpipe_content_sha256"
#: global attribute: ``stage:hash`` of every product the stage read, ``; ``-separated
INPUT_HASHES = "tqpipe_input_hashes"


def content_hash(ds: xr.Dataset) -> str:
    """SHA-256 of the global attributes (but this hash) and of every variable in name order:
    name, dimensions, shape, dtype, attributes (canonical JSON) and the values' bytes. The same
    after a write and a read."""
    digest = hashlib.sha256()
    attrs = {k: v for k, v in ds.attrs.items() if k != CONTENT_HASH}
    digest.update(json.dumps(attrs, sort_keys=True, separators=(",", ":"), default=_jsonable).encode())
    for name in sorted(ds.variables):
        var = ds.variables[name]
        values = var.values
        if values.dtype.kind in "OUS":  # strings: their text, whatever the in-memory width
            kind, payload = "str", json.dumps([str(v) for v in values.ravel()]).encode()
        else:
            kind, payload = values.dtype.str, np.ascontiguousarray(values).tobytes()
        head = [str(name), [str(d) for d in var.dims], list(values.shape), kind, dict(var.attrs)]
        digest.update(json.dumps(head, sort_keys=True, separators=(",", ":"), default=_jsonable).encode())
        digest.update(payload)
    return digest.hexdigest()


def verify_product(path: str | os.PathLike) -> str | None:
    """Why the product at ``path`` is corrupt (one line), or None when it opens, every HDF5
    checksum holds and its content matches its recorded hash. A file without the hash (written
    by another tool) is only opened and read."""
    try:
        handle = xr.open_dataset(path, engine="netcdf4")
    except Exception as exc:  # noqa: BLE001 - truncated or overwritten: netCDF/HDF5 errors of any type
        return f"cannot be opened as netCDF: {_reason(exc, path)}"
    try:
        with handle:
            ds = handle.load()  # reading every chunk verifies its Fletcher-32 checksum
    except Exception as exc:  # noqa: BLE001
        return f"its data cannot be read (a failed HDF5 checksum or a damaged chunk): {_reason(exc, path)}"
    want = ds.attrs.get(CONTENT_HASH)
    if want is not None and content_hash(ds) != want:
        return "its content does not match its recorded SHA-256"
    return None


def _reason(exc: Exception, path: str | os.PathLike) -> str:
    """The first line of a netCDF/HDF5 error without the file name the caller already gives."""
    text = (str(exc).splitlines() or [type(exc).__name__])[0]
    return text.replace(f": {str(path)!r}", "").replace(str(path), "the file").strip() or type(exc).__name__


def remove_corrupt_products(root: str | os.PathLike, seen: str | os.PathLike | None = None
                            ) -> list[tuple[Path, str]]:
    """Verify every netCDF product under ``root``; delete each corrupt one (Snakemake then makes it
    again, and everything downstream of it). Returns (path, reason) of each removed file.

    ``seen``: a JSON file of the (size, mtime) of products verified before; a product unchanged
    since is not read again, so a run pays for each product's check once."""
    root = Path(root)
    known = _load_seen(seen)
    good, removed = {}, []
    for path in sorted(root.rglob("*.nc")) if root.is_dir() else []:
        if path.name.startswith(".") or not path.is_file():
            continue  # temporaries of a write in progress are not products
        stat = path.stat()
        stamp = [stat.st_size, stat.st_mtime_ns]
        if known.get(str(path)) == stamp:
            good[str(path)] = stamp
            continue
        reason = verify_product(path)
        if reason is None:
            good[str(path)] = stamp
            continue
        path.unlink(missing_ok=True)
        removed.append((path, reason))
        log.warning("%s is corrupt (%s); removed", path, reason)
    if seen is not None and good != known:
        Path(seen).parent.mkdir(parents=True, exist_ok=True)
        write_text(seen, json.dumps(good, sort_keys=True, indent=0))
    return removed


def _load_seen(seen: str | os.PathLike | None) -> dict:
    if seen is None or not Path(seen).is_file():
        return {}
    try:
        return json.loads(Path(seen).read_text())
    except (OSError, ValueError):  # a damaged cache only costs a full check
        return {}


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write a text product atomically (temporary file, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = atomic_target(path)
    try:
        with open(tmp, "w") as handle:
            handle.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def cf_attrs(units: str, long_name: str, **extra: Any) -> dict[str, Any]:
    """Attribute dict for a variable: ``units``, ``long_name`` and anything extra."""
    return {"units": units, "long_name": long_name, **extra}
