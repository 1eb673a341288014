"""Compare two results directories product by product: byte identity of a refactoring.

Every netCDF file under DIR_A must exist under DIR_B with the same variables (values equal
bit for bit, dtypes, dims and attributes equal) and the same global attributes, except
``tqpipe_source_hash`` (it changes with any code edit) and any ``--ignore-attr``; every
``.csv`` file must be equal byte for byte. Files only in DIR_B are listed as new products.
Prints each difference; exit status 1 if there is any. Never part of the test suite.

    .venv/bin/python benchmarks/compare_products.py DIR_A DIR_B [--ignore-attr params_hash]

With ``--numbers REL`` it checks agreement instead of identity (a change of numerics, e.g. a
faster kernel): every numeric column of the CSV files present in both (``summary.csv``,
``feasibility.csv``, ``monte_carlo.csv``) within REL relative, every text column (verdicts,
channels) equal, and the estimates of every estimate product (``estimate``,
``method_estimate``, ``rotation_estimate``) within ``--sigma`` (default 0.05) of their Fisher
σ. It prints the worst column and coefficient per file.

    .venv/bin/python benchmarks/compare_products.py DIR_A DIR_B --numbers 0.01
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
                rel = ""
                if xa.dtype.kind in "fc" and xa.size:  # how far apart, relative to the variable's largest value
                    rel = f", largest {np.nanmax(np.abs(xa - xb)) / max(np.nanmax(np.abs(xa)), 1e-300):.2g} relative"
                out.append(f"{name}: variable {var!r} values differ ({n} element(s){rel})")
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


def _numeric(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def _relative(a: float, b: float) -> float:
    if a == b or (a != a and b != b):  # equal, both inf of one sign, or both NaN
        return 0.0
    scale = max(abs(a), abs(b))
    return abs(a - b) / scale if np.isfinite(scale) and scale > 0 else float("inf")


def compare_csv_numbers(path_a: Path, path_b: Path, rel: float) -> tuple[list[str], dict[str, float]]:
    """(failures, worst relative difference per numeric column) of two CSV files row by row."""
    import csv

    with open(path_a, newline="") as fa, open(path_b, newline="") as fb:
        rows_a, rows_b = list(csv.DictReader(fa)), list(csv.DictReader(fb))
    if len(rows_a) != len(rows_b) or (rows_a and rows_a[0].keys() != rows_b[0].keys()):
        return [f"{path_b}: rows or columns differ ({len(rows_a)} vs {len(rows_b)} rows)"], {}
    worst: dict[str, float] = {}
    fails = []
    for k, (ra, rb) in enumerate(zip(rows_a, rows_b)):
        for col, ta in ra.items():
            tb = rb[col]
            na, nb = _numeric(ta), _numeric(tb)
            if na is None or nb is None:
                if ta != tb:
                    fails.append(f"{path_b}: row {k + 2} column {col!r}: {ta!r} != {tb!r}")
                continue
            d = _relative(na, nb)
            worst[col] = max(worst.get(col, 0.0), d)
    fails += [f"{path_b}: column {c!r} differs by {d:.3g} relative (> {rel:g})" for c, d in worst.items() if d > rel]
    return fails, worst


def compare_estimates(path_a: Path, path_b: Path, sigma: float) -> tuple[list[str], dict[str, float]]:
    """(failures, worst |difference| / Fisher σ per estimate variable) of two estimate products."""
    worst, fails = {}, []
    with xr.open_dataset(path_a) as a, xr.open_dataset(path_b) as b:
        if "fisher_sigma" not in a:
            return [], {}
        scale = a["fisher_sigma"].values
        for var in ("estimate", "method_estimate", "rotation_estimate"):
            if var in a and var in b:
                d = float(np.nanmax(np.abs(a[var].values - b[var].values) / scale))
                worst[var] = d
                if not d <= sigma:
                    fails.append(f"{path_b}: {var} differs by {d:.3g} Fisher sigma (> {sigma:g})")
    return fails, worst


def compare_numbers(dir_a: Path, dir_b: Path, rel: float, sigma: float) -> tuple[list[str], int]:
    """Agreement of the CSV numbers and the estimates of two results directories."""
    fails, compared = [], 0
    for pa in sorted(p for p in dir_a.rglob("*") if p.suffix in (".nc", ".csv")):
        pb = dir_b / pa.relative_to(dir_a)
        if not pb.exists():
            fails.append(f"{pa.relative_to(dir_a)}: missing in {dir_b}")
            continue
        f, worst = compare_csv_numbers(pa, pb, rel) if pa.suffix == ".csv" else compare_estimates(pa, pb, sigma)
        if worst:
            compared += 1
            col, d = max(worst.items(), key=lambda kv: kv[1])
            unit = "relative" if pa.suffix == ".csv" else "Fisher sigma"
            print(f"{pa.relative_to(dir_a)}: worst {col} {d:.3g} {unit}")
        fails += f
    return fails, compared


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir_a", type=Path)
    ap.add_argument("dir_b", type=Path)
    ap.add_argument("--ignore-attr", action="append", default=[],
                    help="a further global attribute to leave out (repeatable)")
    ap.add_argument("--numbers", type=float, metavar="REL",
                    help="check agreement within REL (CSV numbers) and --sigma (estimates) instead of identity")
    ap.add_argument("--sigma", type=float, default=0.05, help="estimates: tolerance in Fisher sigma")
    args = ap.parse_args(argv)
    if args.numbers is not None:
        fails, compared = compare_numbers(args.dir_a, args.dir_b, args.numbers, args.sigma)
        for f in fails:
            print(f)
        print(f"{compared} file(s) compared, {len(fails)} outside tolerance (CSV {args.numbers:g} relative, "
              f"estimates {args.sigma:g} Fisher sigma)")
        return 1 if fails else 0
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
