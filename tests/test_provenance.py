"""Provenance that tracks the code: products record the library-source hash, and an edit of
the library reruns the rules (Snakemake's params trigger)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import xarray as xr

from tqpipe import provenance, stages
from tqpipe.dag import params as stage_params
from tqpipe.config import validate_config

PACKAGE = Path(provenance.__file__).resolve().parent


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


def test_editing_the_library_reruns_the_rules(tmp_path, workdir, snakemake):
    work = workdir("w")
    env = dict(os.environ)
    tiny = ("--configfile", "tiny.yaml")
    res = snakemake(work, *tiny, "--cores", "1", "results/orbits.nc", env=env)
    assert res.returncode == 0, res.stderr[-2000:]
    res = snakemake(work, *tiny, "-n", "results/orbits.nc", env=env)
    assert "Nothing to be done" in res.stdout + res.stderr
    # the same library with one edited comment, first on the path
    edited = tmp_path / "lib"
    shutil.copytree(PACKAGE, edited / "tqpipe", ignore=shutil.ignore_patterns("__pycache__"))
    mod = edited / "tqpipe" / "physics" / "orbits.py"
    mod.write_text(mod.read_text() + "\n# an edit\n")
    env["PYTHONPATH"] = str(edited) + os.pathsep + env.get("PYTHONPATH", "")
    res = snakemake(work, *tiny, "-n", "results/orbits.nc", env=env)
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
