"""Provenance that tracks the code: products record the library-source hash, and an edit of
the library reruns the rules (Snakemake's params trigger)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import xarray as xr

from tqpipe import provenance, stages
from tqpipe.dag import params as stage_params
from tqpipe.config import validate_config

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = Path(provenance.__file__).resolve().parent
TINY = ("duration: 150.0\nvariants:\n  modes: [single]\n  modulations: ['off']\n  bands: [hf]\n"
        "estimation:\n  edge_tolerance: 1.0e-2\nfigures:\n  noise_budget: {variants: []}\n")


def test_the_hash_changes_with_any_source_byte(tmp_path):
    copy = tmp_path / "tqpipe"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    first = provenance.hash_tree(copy)
    assert first == provenance.source_hash()
    (copy / "__pycache__").mkdir()
    (copy / "__pycache__" / "x.pyc").write_bytes(b"compiled")  # not source: ignored
    assert provenance.hash_tree(copy) == first
    schema = copy / "data" / "config.schema.yaml"
    schema.write_text(schema.read_text() + "\n")
    assert provenance.hash_tree(copy) != first


def test_products_record_the_source_hash(tmp_path):
    cfg = validate_config({"duration": 120.0})
    out = tmp_path / "orbits.nc"
    stages.run_orbits(stage_params.orbit_params(cfg), out)
    with xr.open_dataset(out) as ds:
        assert ds.attrs["tqpipe_source_hash"] == provenance.source_hash()
        assert "tqpipe_version" in ds.attrs


def _snakemake(work: Path, env: dict, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "snakemake", "--configfile", "tiny.yaml", *args], cwd=work,
                          env=env, capture_output=True, text=True, timeout=600)


def test_editing_the_library_reruns_the_rules(tmp_path):
    work = tmp_path / "w"
    work.mkdir()
    shutil.copy(ROOT / "Snakefile", work / "Snakefile")
    for sub in ("workflow", "config", "profiles"):
        shutil.copytree(ROOT / sub, work / sub)
    (work / "tiny.yaml").write_text(TINY)
    env = dict(os.environ)
    res = _snakemake(work, env, "--cores", "1", "results/orbits.nc")
    assert res.returncode == 0, res.stderr[-2000:]
    res = _snakemake(work, env, "-n", "results/orbits.nc")
    assert "Nothing to be done" in res.stdout + res.stderr
    # the same library with one edited comment, first on the path
    edited = tmp_path / "lib"
    shutil.copytree(PACKAGE, edited / "tqpipe", ignore=shutil.ignore_patterns("__pycache__"))
    mod = edited / "tqpipe" / "physics" / "orbits.py"
    mod.write_text(mod.read_text() + "\n# an edit\n")
    env["PYTHONPATH"] = str(edited) + os.pathsep + env.get("PYTHONPATH", "")
    res = _snakemake(work, env, "-n", "results/orbits.nc")
    out = res.stdout + res.stderr
    assert res.returncode == 0, out[-2000:]
    assert "orbits" in out and "Nothing to be done" not in out and "params" in out.lower(), out[-2000:]


def test_figures_record_the_source_hash(tmp_path):
    import matplotlib.pyplot as plt
    from PIL import Image

    from tqpipe.plots.common import save_figure

    fig, ax = plt.subplots()
    ax.plot([0, 1])
    path = save_figure(fig, tmp_path / "f.png", dpi=50)
    with Image.open(path) as png:
        assert png.text["Source"] == provenance.provenance_line()
        assert "Software" not in png.text
