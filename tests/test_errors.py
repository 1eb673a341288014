"""One line per error: the workflow scripts' failures and a full disk are named in one line."""

from __future__ import annotations

import errno
import os
import subprocess
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import xarray as xr

from tqpipe import io
from tqpipe.dag.errors import error_line
from tqpipe.dag.scripting import run_script


def _snakemake(log):
    return SimpleNamespace(rule="estimate", log=[str(log)] if log else [])


def _fail(_):
    raise ValueError("estimation.bands.hf = (0.1, 3.0) Hz must satisfy\n 0 < low < high < fs/2")


def test_a_failing_script_ends_in_one_line_and_logs_its_traceback(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("TQPIPE_DEBUG", raising=False)
    log = tmp_path / "estimate.log"
    with pytest.raises(SystemExit) as info:
        run_script(_fail, _snakemake(log))
    assert info.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"tqpipe estimate: error: estimation.bands.hf = (0.1, 3.0) Hz must satisfy 0 < low < high < "
                   f"fs/2 (traceback in {log})"]
    assert "Traceback" in log.read_text() and "ValueError" in log.read_text()


def test_tqpipe_debug_gives_the_traceback(tmp_path, monkeypatch):
    monkeypatch.setenv("TQPIPE_DEBUG", "1")
    with pytest.raises(ValueError, match="must satisfy"):
        run_script(_fail, _snakemake(tmp_path / "x.log"))


def test_os_errors_name_their_cause_and_file():
    full = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), "results/tdi/single_off.nc")
    assert error_line("tdi", full) == "tqpipe tdi: error: no space left on device writing results/tdi/single_off.nc"
    denied = PermissionError(errno.EACCES, os.strerror(errno.EACCES), "results/orbits.nc")
    assert error_line("orbits", denied) == "tqpipe orbits: error: Permission denied: results/orbits.nc"


@pytest.mark.skipif(os.geteuid() != 0, reason="mounting a tiny tmpfs needs root")
def test_a_full_disk_is_named_and_leaves_nothing(tmp_path):
    mount = tmp_path / "small"
    mount.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mount)]).returncode:
        pytest.skip("cannot mount a tmpfs here")
    try:
        ds = xr.Dataset({"x": (("time",), np.zeros(200_000), {"units": "m", "long_name": "zeros"})},
                        coords={"time": ("time", np.arange(200_000.0), {"units": "s", "long_name": "time"})})
        target = mount / "big.nc"
        with pytest.raises(OSError) as info:
            io.write_dataset(ds, target, stage="test", title="a product larger than the disk")
        assert info.value.errno == errno.ENOSPC and info.value.filename == str(target)
        assert error_line("test", info.value).endswith(f"no space left on device writing {target}")
        assert list(Path(mount).iterdir()) == []  # neither the product nor a temporary
    finally:
        # lazy: an HDF5 handle the failed write left to the garbage collector keeps the mount busy
        subprocess.run(["umount", "-l", str(mount)])


def _check(*args):
    from tqpipe import cli

    return cli.main(["check", *map(str, args)])


def test_tqpipe_check_accepts_the_shipped_configs(capsys):
    root = Path(__file__).resolve().parents[1]
    assert _check(root / "config/config.yaml", root / "config/ci.yaml") == 0
    assert capsys.readouterr().out.strip().endswith("valid")


@pytest.mark.parametrize("text, fragment", [
    (None, "does not exist"),
    ("estimation:\n  bands: {hf: [0.1, 1.0]\n", "YAML syntax error at line 3, column 1"),
    ("estimation:\n  estimators: [ls, nope]\n", "invalid config key estimation.estimators.1"),
    ("duration: 3600.0\nestimation: {estimators: [fd], fd: {band: [1.0e-3, 2.0e-3]}}\n", "estimation.fd.band"),
])
def test_tqpipe_check_names_the_file_or_key_in_one_line(tmp_path, capsys, text, fragment):
    path = tmp_path / "bad.yaml"
    if text is not None:
        path.write_text(text)
    assert _check(path) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("tqpipe check: error: ") and fragment in err[0], err
    if text is None or "syntax" in fragment:
        assert str(path) in err[0]
