"""Shared fixtures: a copy of the project to run Snakemake in, the Snakemake runner, the tiny
config, and the job-count reader of a Snakemake log.

Tiers (pyproject.toml markers): ``pytest -m "not slow"`` is the quick loop (unit and contract
tests, dry runs); ``slow`` holds the whole-DAG, cluster, chromium and long physics tests.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
#: what Snakemake needs of the project to build and run the DAG
PROJECT_PARTS = ("workflow", "config", "profiles")
#: the smallest DAG of one variant (150 s, one band): dry runs and single stages
TINY = ("duration: 150.0\nvariants:\n  modes: [single]\n  modulations: ['off']\n  bands: [hf]\n"
        "estimation:\n  edge_tolerance: 1.0e-2\nfigures:\n  noise_budget: {variants: []}\n")


def _copy_project(base: Path, name: str) -> Path:
    """``base/name``: the Snakefile, workflow/, config/, profiles/ and tiny.yaml, so that a run
    writes its results/ and .snakemake/ there and never in the checkout."""
    work = base / name
    work.mkdir(parents=True)
    shutil.copy(ROOT / "Snakefile", work / "Snakefile")
    for part in PROJECT_PARTS:
        shutil.copytree(ROOT / part, work / part)
    (work / "tiny.yaml").write_text(TINY)
    return work


def _run_snakemake(work: Path, *args: str, env: dict | None = None,
                   timeout: float = 900) -> subprocess.CompletedProcess:
    # `python -m snakemake` of this interpreter: the jobs import the tqpipe of this environment
    return subprocess.run([sys.executable, "-m", "snakemake", *args], cwd=work, env=env,
                          capture_output=True, text=True, timeout=timeout)


def _job_counts(log: str) -> dict[str, int]:
    """Jobs per rule from the "Job stats" table of a Snakemake log (a dry run's or a run's)."""
    block = log.split("Job stats:", 1)[1]
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"^(\w+)\s+(\d+)$", block, flags=re.M)}


@pytest.fixture(scope="session")
def tiny_config() -> str:
    """YAML text of the tiny config (deep-merged onto config/config.yaml)."""
    return TINY


@pytest.fixture(scope="session")
def copy_project():
    """``copy_project(base, name)`` -> a fresh project copy in ``base/name`` (with tiny.yaml)."""
    return _copy_project


@pytest.fixture
def workdir(tmp_path):
    """``workdir(name)`` -> a fresh project copy under this test's tmp_path."""
    return lambda name: _copy_project(tmp_path, name)


@pytest.fixture(scope="session")
def snakemake():
    """``snakemake(work, *args, env=None, timeout=900)`` -> the CompletedProcess (not checked)."""
    return _run_snakemake


@pytest.fixture(scope="session")
def job_counts():
    """``job_counts(log)`` -> {rule: number of jobs} of a Snakemake log."""
    return _job_counts


@pytest.fixture(scope="session")
def tiny_dry_run(tmp_path_factory) -> SimpleNamespace:
    """One ``snakemake -n --configfile tiny.yaml`` per session (per xdist worker), read by every
    test that asks what the tiny DAG schedules: ``.log`` (stdout and stderr), ``.stdout``, ``.work``."""
    work = _copy_project(tmp_path_factory.mktemp("tiny_dry_run"), "work")
    res = _run_snakemake(work, "-n", "--configfile", "tiny.yaml")
    assert res.returncode == 0, res.stderr[-2000:]
    return SimpleNamespace(work=work, stdout=res.stdout, log=res.stdout + res.stderr)


@pytest.fixture(scope="session")
def tdi_algebra():
    """Commuting-delay symbolic TDI algebra (sympy): one positive symbol per link ``X`` (d_ij !=
    d_ji), laser symbols ``P`` and clock symbols ``Q`` per spacecraft, and the helpers
    ``op_symbol``, ``apply_poly`` and ``laser_content``."""
    sp = pytest.importorskip("sympy")
    from tqpipe import labels
    from tqpipe.tdi.combination import split_operator

    X = {link: sp.Symbol(f"x{link}", positive=True) for link in labels.LINKS}
    P = {s: sp.Symbol(f"p{s}") for s in labels.SPACECRAFT}
    Q = {s: sp.Symbol(f"q{s}") for s in labels.SPACECRAFT}

    def op_symbol(op: str, sym=X):
        kind, link = split_operator(op)
        return sym[link] if kind == "D" else 1 / sym[link[::-1]]  # A_ij = D_ji^-1

    def apply_poly(poly, value, sym=X):
        return sum(c * sp.Mul(*[op_symbol(o, sym) for o in ch]) * value for ch, c in poly.items())

    def laser_content(comb, sym=X):
        """eta_ij = D_ij p_j - p_i (tqpipe sign), p_i the left laser of spacecraft i."""
        expr = 0
        for meas, poly in comb.items():
            ij = meas[-2:]
            expr += apply_poly(poly, sym[ij] * P[ij[1]] - P[ij[0]], sym)
        return sp.simplify(sp.together(sp.expand(expr)))

    return SimpleNamespace(X=X, P=P, Q=Q, op_symbol=op_symbol, apply_poly=apply_poly, laser_content=laser_content)


#: the small Monte Carlo DAG: two seeds of one variant, ls and fd (fd's Cramér–Rao bound: the
#: feasibility map), a noise budget and a one-point sweep, so that every stage that draws a figure
#: runs once. 600 s: fd's band starts at 0.01 Hz, no Fourier bin lies below 1/600 Hz. noise.f_min
#: 1e-4 Hz, far below 1/600 Hz: the noise synthesis pads the data by 12 e-folds of f_min, 19 100 s
#: instead of 191 000 s, which was most of each measurement job
MONTE_CARLO_DAG = """duration: 600.0
noise: {f_min: 1.0e-4}
tdi:
  channels: [X, Y, Z, C3_14_r1, C3_14_r2, C3_14_r3]
estimation:
  estimators: [ls, fd]
  edge_tolerance: 1.0e-2
  fd: {band: [0.01, 1.0]}
variants:
  modes: [single]
  modulations: ['off']
  channels: [C3_14]
  bands: [hf]
  dws_bias_check: {enabled: false}
figures:
  noise_budget: {variants: [single_off], duration: 600.0}
monte_carlo:
  enabled: true
  seeds: 2
sweep:
  enabled: true
  estimates: [single_off_C3_14]
  parameters:
    - {name: isi_readout, paths: [noise.readout_isi_carrier.level], factors: [0.2]}
"""


@pytest.fixture(scope="session")
def monte_carlo_dag(tmp_path_factory) -> SimpleNamespace:
    """The whole DAG of MONTE_CARLO_DAG (``mc.yaml``), run once per session with one core: ``.work``
    (the project copy, results/ in it), ``.log`` (the run's stdout and stderr) and ``.args`` (the
    --configfile arguments). Tests that use it read it and never change it (copy ``.work`` first);
    they carry ``xdist_group("monte_carlo_dag")`` so that one xdist worker runs them all."""
    work = _copy_project(tmp_path_factory.mktemp("monte_carlo_dag"), "work")
    (work / "mc.yaml").write_text(MONTE_CARLO_DAG)
    args = ("--configfile", "mc.yaml")
    res = _run_snakemake(work, "--cores", "1", *args)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return SimpleNamespace(work=work, log=res.stdout + res.stderr, args=args)


def _truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _overwrite(path: Path) -> None:
    size = path.stat().st_size
    path.write_bytes(np.random.default_rng(1).integers(0, 256, size, dtype=np.uint8).tobytes())


def _flip_a_data_bit(path: Path) -> None:
    import h5py

    with h5py.File(path) as f:  # a byte in the middle of the first chunk of the largest data variable
        chunked = sorted(k for k in f if isinstance(f[k], h5py.Dataset) and f[k].chunks)
        # a data variable, not a coordinate (netCDF reads coordinates when it opens the file)
        name = max(chunked, key=lambda k: (not h5py.h5ds.is_scale(f[k].id), f[k].size * f[k].dtype.itemsize))
        info = f[name].id.get_chunk_info(0)
        offset = info.byte_offset + info.size // 2
    with open(path, "r+b") as handle:
        handle.seek(offset)
        byte = handle.read(1)[0]
        handle.seek(offset)
        handle.write(bytes([byte ^ 0x10]))


@pytest.fixture(scope="session")
def damage():
    """Ways to corrupt a netCDF product in place: ``truncate`` (half the file), ``overwrite``
    (random bytes, same size), ``flip_a_data_bit`` (one bit inside a data chunk)."""
    return SimpleNamespace(truncate=_truncate, overwrite=_overwrite, flip_a_data_bit=_flip_a_data_bit)


#: the smallest DAG that runs every stage kind: the whole-DAG reproducibility tests
#: (tests/test_reliability.py) and the cluster test (tests/test_cluster.py) run it
RELIABILITY_CONFIG = "config/reliability.yaml"
#: products the reproducibility tests compare byte for byte (figures are not part of that promise)
PRODUCT_SUFFIXES = (".nc", ".csv", ".md")


def _reliability_command(*extra: str) -> list[str]:
    # the documented command (the profile in profiles/default is picked up by itself)
    return [sys.executable, "-m", "snakemake", "--configfile", RELIABILITY_CONFIG, *extra]


def _reliability_env(cache: Path) -> dict:
    # this tree's tqpipe whatever is installed, as the cluster test's jobs import it
    path = os.pathsep.join(p for p in (str(ROOT / "src"), os.environ.get("PYTHONPATH")) if p)
    return {**os.environ, "NUMBA_CACHE_DIR": str(cache), "PYTHONPATH": path}


def _reliability_run(work: Path, cache: Path, *extra: str, malloc: str = "reuse") -> None:
    env = {**_reliability_env(cache), "TQPIPE_MALLOC": malloc}  # tqpipe.dag.allocator
    res = subprocess.run(_reliability_command(*extra), cwd=work, env=env, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]


def _product_checksums(work: Path) -> dict[str, str]:
    results = work / "results"
    return {str(p.relative_to(results)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(results.rglob("*")) if p.is_file() and p.suffix in PRODUCT_SUFFIXES}


@pytest.fixture(scope="session")
def reliability() -> SimpleNamespace:
    """Runs of the reliability DAG: ``command(*extra)`` (argv), ``env(cache)`` (with that numba
    cache), ``run(work, cache, *extra)`` (checked), ``checksums(work)`` (of the products)."""
    return SimpleNamespace(command=_reliability_command, env=_reliability_env, run=_reliability_run,
                           checksums=_product_checksums)


@pytest.fixture(scope="session")
def reliability_reference(tmp_path_factory):
    """Clean run of the reliability DAG: empty NUMBA_CACHE_DIR, one core, glibc's own allocator
    thresholds (the other runs keep freed blocks: the bytes may not depend on it). Returns (checksums,
    warm cache dir, base dir); the run's project copy is ``base / "reference"``. Tests that use
    it carry ``xdist_group("reliability")``."""
    base = tmp_path_factory.mktemp("reliability")
    cache = base / "numba-cache"
    work = _copy_project(base, "reference")
    _reliability_run(work, cache, "--cores", "1", malloc="default")
    sums = _product_checksums(work)
    names = set(sums)
    # every stage kind is in the comparison
    for expected in ("orbits.nc", "jitter/single_off.nc", "measurements/single_off.nc", "tdi/single_off.nc",
                     "estimates/single_off_C3_14_hf.nc", "summary.csv", "claims.md"):
        assert expected in names, sorted(names)
    assert any(cache.rglob("*.nbi")), "the reference run did not fill the numba cache"
    # provenance of the non-netCDF products: claims.md footer, PNG text chunk
    from PIL import Image

    from tqpipe.provenance import source_hash

    claims = (work / "results" / "claims.md").read_text()
    assert claims.rstrip().endswith(f"source sha256 {source_hash()} -->")
    with Image.open(work / "results" / "figures" / "orbits.png") as png:
        assert source_hash() in png.text["Source"]
    return sums, cache, base
