"""Compare two results directories product by product: byte identity of a refactoring.

Every netCDF file under DIR_A must exist under DIR_B with the same variables (values equal
bit for bit, dtypes, dims and attributes equal) and the same global attributes, except
``tqpipe_source_hash`` (it changes with any code edit) and any ``--ignore-attr``; every
``.csv`` file must be equal byte for byte. Files only in DIR_B are listed as new products.
Prints each difference; exit status 1 if there is any. Never part of the test suite.

    .venv/bin/python benchmarks/compare_products.py DIR_A DIR_B [--ignore-attr params_hash]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import xarray as xr

#: global attributes that differ between any two builds of the source
ALWAYS_IGNORED = ("tqpipe_source_hash",)


def _same_value(a: object, b: object) -> bool:
    # attributes may be arrays (compared bitwise, NaN == NaN) or scalars and strings
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    return type(a) is type(b) and (a == b or (a != a and b != b))


def _attr_diffs(where: str, a: dict, b: dict, ignored: set[str]) -> list[str]:
    out = []
    for key in sorted(set(a) | set(b)):
        if key in ignored:
            continue
        if key not in a or key not in b:
            out.append(f"{where}: attribute {key!r} only in {'B' if key not in a else 'A'}")
        elif not _same_value(a[key], b[key]):
            out.append(f"{where}: attribute {key!r} differs: {a[key]!r} != {b[key]!r}")
    return out


def compare_netcdf(path_a: Path, path_b: Path, ignored: set[str]) -> list[str]:
    """Differences between two netCDF files (empty list: identical up to ``ignored``)."""
    name = str(path_b)
    with xr.open_dataset(path_a, decode_cf=False, decode_times=False) as a, \
            xr.open_dataset(path_b, decode_cf=False, decode_times=False) as b:
        out = _attr_diffs(name, dict(a.attrs), dict(b.attrs), ignored)
        for var in sorted(set(a.variables) | set(b.variables)):
            if var not in a.variables or var not in b.variables:
                out.append(f"{name}: variable {var!r} only in {'B' if var not in a.variables else 'A'}")
                continue
            va, vb = a.variables[var], b.variables[var]
            if va.dims != vb.dims or va.dtype != vb.dtype or va.shape != vb.shape:
                out.append(f"{name}: variable {var!r} dims/dtype/shape {va.dims} {va.dtype} {va.shape} != "
                           f"{vb.dims} {vb.dtype} {vb.shape}")
                continue
            xa, xb = va.values, vb.values
            same = (xa == xb).all() if xa.dtype.kind in "OUS" else xa.tobytes() == xb.tobytes()
            if not same:
                n = int(np.count_nonzero(xa != xb)) if xa.dtype.kind not in "OUS" else -1
                out.append(f"{name}: variable {var!r} values differ ({n} element(s))")
            out += _attr_diffs(f"{name}:{var}", dict(va.attrs), dict(vb.attrs), set())
    return out


def compare_dirs(dir_a: Path, dir_b: Path, ignored: set[str]) -> tuple[list[str], list[Path], int]:
    """(differences, files only in B, number of files compared)."""
    diffs: list[str] = []
    compared = 0
    for pa in sorted(p for p in dir_a.rglob("*") if p.suffix in (".nc", ".csv")):
        rel = pa.relative_to(dir_a)
        pb = dir_b / rel
        if not pb.exists():
            diffs.append(f"{rel}: missing in {dir_b}")
            continue
        compared += 1
        if pa.suffix == ".csv":
            if pa.read_bytes() != pb.read_bytes():
                diffs.append(f"{rel}: csv differs")
        else:
            diffs += compare_netcdf(pa, pb, ignored)
    new = sorted(p.relative_to(dir_b) for p in dir_b.rglob("*") if p.suffix in (".nc", ".csv")
                 and not (dir_a / p.relative_to(dir_b)).exists())
    return diffs, new, compared


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir_a", type=Path)
    ap.add_argument("dir_b", type=Path)
    ap.add_argument("--ignore-attr", action="append", default=[],
                    help="a further global attribute to leave out (repeatable)")
    args = ap.parse_args(argv)
    ignored = set(ALWAYS_IGNORED) | set(args.ignore_attr)
    diffs, new, compared = compare_dirs(args.dir_a, args.dir_b, ignored)
    for d in diffs:
        print(d)
    for p in new:
        print(f"new product (only in B): {p}")
    print(f"{compared} file(s) compared, {len(diffs)} difference(s), {len(new)} new; ignored global "
          f"attributes: {', '.join(sorted(ignored))}")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
