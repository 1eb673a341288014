"""Stage inputs and command-line failures: NaN/inf in an input is refused naming the file and
the variable; a CLI error is one line and exit status 2, and leaves no output behind."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from tqpipe import cli, stages
from tqpipe.io import DataContractError

ROOT = Path(__file__).resolve().parents[1]
CONFIG = str(ROOT / "config" / "config.yaml")


@pytest.fixture(scope="module")
def products(tmp_path_factory, tiny_config):
    """orbits.nc and jitter/single_off.nc of a 2-minute run, made with the CLI."""
    d = tmp_path_factory.mktemp("inputs")
    (d / "tiny.yaml").write_text(tiny_config)
    args = ["--config", CONFIG, "--config", str(d / "tiny.yaml")]
    assert cli.main(["orbits", *args, "--out", str(d / "orbits.nc")]) == 0
    assert cli.main(["jitter", *args, "--orbits", str(d / "orbits.nc"), "--out", str(d / "jitter.nc")]) == 0
    return d, args


def _spoil(src: Path, dst: Path, variable: str, value: float) -> Path:
    """Copy of ``src`` with one value of ``variable`` replaced (written without the contract)."""
    with xr.open_dataset(src) as handle:
        ds = handle.load()
    data = ds[variable].values.copy()
    data.flat[data.size // 2] = value
    ds[variable].values = data
    ds.to_netcdf(dst)
    return dst


def _one_line_error(capsys, stage: str) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"tqpipe {stage}: error:"), err
    assert "Traceback" not in err
    return err


@pytest.mark.parametrize("variable, value", [("dws_eta_measured", np.nan), ("mosa_yaw", np.inf),
                                             ("dws_phi", -np.inf)])
def test_measurements_refuse_non_finite_jitter_naming_file_and_variable(products, capsys, tmp_path, variable,
                                                                        value):
    d, args = products
    bad = _spoil(d / "jitter.nc", tmp_path / "bad_jitter.nc", variable, value)
    out = tmp_path / "m.nc"
    assert cli.main(["measurements", *args, "--orbits", str(d / "orbits.nc"), "--jitter", str(bad),
                     "--out", str(out)]) == 2
    err = _one_line_error(capsys, "measurements")
    assert str(bad) in err and repr(variable) in err and "NaN/inf" in err
    assert not out.exists()


@pytest.mark.parametrize("variable", ["ltt", "psi", "ranging_bias"])
def test_orbit_readers_refuse_non_finite_values(products, tmp_path, variable):
    d, _ = products
    bad = _spoil(d / "orbits.nc", tmp_path / "bad_orbits.nc", variable, np.nan)
    with pytest.raises(DataContractError, match=rf"{bad}: variable '{variable}' has 1 NaN/inf"):
        stages.read_orbits(bad)


def test_unwritable_out_is_one_line_and_exit_2(products, capsys, tmp_path):
    d, args = products
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    out = blocker / "orbits.nc"  # its folder is a file: OSError on any machine, even as root
    assert cli.main(["orbits", *args, "--out", str(out)]) == 2
    err = _one_line_error(capsys, "orbits")
    assert str(blocker) in err
    assert list(tmp_path.iterdir()) == [blocker]


def test_cli_runs_the_dag_build_checks(products, capsys, tmp_path):
    d, args = products
    bad = tmp_path / "bad.yaml"
    bad.write_text("closed_loop:\n  computation_delay: 100000\n")  # a MemoryError in the job before
    out = tmp_path / "j.nc"
    assert cli.main(["jitter", *args, "--config", str(bad), "--orbits", str(d / "orbits.nc"),
                     "--out", str(out)]) == 2
    assert "closed_loop.computation_delay" in _one_line_error(capsys, "jitter")
    assert not out.exists()


def test_a_failed_figure_leaves_no_orbit_file(products, capsys, tmp_path):
    d, args = products
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    out = tmp_path / "orbits.nc"
    assert cli.main(["orbits", *args, "--out", str(out), "--figure", str(blocker / "orbits.png")]) == 2
    _one_line_error(capsys, "orbits")
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]  # no temporaries either
