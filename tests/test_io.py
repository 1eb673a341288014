"""Data contract of netCDF products."""

import os
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from tqpipe import io, stages


def _dataset(n=50, fs=5.0):
    t = np.arange(n) / fs
    return xr.Dataset(
        {"ltt": (("link", "time"), np.full((2, n), 0.5777), io.cf_attrs("s", "light travel time"))},
        coords={"time": ("time", t, io.cf_attrs("s", "time")),
                "link": ("link", ["12", "23"], io.cf_attrs("1", "link"))},
    )


def test_write_adds_provenance_and_is_byte_reproducible(tmp_path):
    a, b = tmp_path / "a.nc", tmp_path / "b.nc"
    io.write_dataset(_dataset(), a, stage="test", title="t", params={"x": 1.0}, seed=3)
    io.write_dataset(_dataset(), b, stage="test", title="t", params={"x": 1.0}, seed=3)
    assert a.read_bytes() == b.read_bytes()
    ds = io.read_dataset(a)
    assert ds.attrs["params_hash"] == io.params_hash({"x": 1.0})
    assert ds.attrs["seed"] == 3 and ds.attrs["Conventions"].startswith("CF")
    assert not any("date" in k.lower() or "time" in k.lower() for k in ds.attrs)
    io.write_dataset(_dataset(), b, stage="test", title="t", params={"x": 2.0}, seed=3)
    assert io.read_dataset(b).attrs["params_hash"] != ds.attrs["params_hash"]


def test_nan_is_an_error_naming_stage_and_variable(tmp_path):
    ds = _dataset()
    ds["ltt"][0, 3] = np.nan
    with pytest.raises(io.DataContractError, match=r"stage 'orbits'.*'ltt'"):
        io.write_dataset(ds, tmp_path / "x.nc", stage="orbits", title="t")
    assert list(tmp_path.iterdir()) == []


def test_missing_units_is_an_error(tmp_path):
    ds = _dataset()
    del ds["ltt"].attrs["units"]
    with pytest.raises(io.DataContractError, match="'ltt'.*units"):
        io.write_dataset(ds, tmp_path / "x.nc", stage="s", title="t")


def test_failed_write_leaves_nothing_behind(tmp_path, monkeypatch):
    def boom(self, *args, **kwargs):
        with open(args[0], "w") as handle:
            handle.write("partial")
        raise RuntimeError("disk full")

    monkeypatch.setattr(xr.Dataset, "to_netcdf", boom)
    with pytest.raises(RuntimeError):
        io.write_dataset(_dataset(), tmp_path / "x.nc", stage="s", title="t")
    assert list(tmp_path.iterdir()) == []


def test_reader_names_file_and_problem(tmp_path):
    path = tmp_path / "orbits.nc"
    io.write_dataset(_dataset(), path, stage="s", title="t")
    with pytest.raises(io.DataContractError, match=rf"{path}.*'psi' is missing"):
        io.read_dataset(path, required={"psi": ("mosa", "time")})
    with pytest.raises(io.DataContractError, match=rf"{path}.*sampling rate is 5 Hz, expected 4 Hz"):
        io.read_dataset(path, fs=4.0)
    with pytest.raises(io.DataContractError, match=rf"{path}.*duration is 10 s, expected 20 s"):
        io.read_dataset(path, fs=5.0, duration=20.0)
    with pytest.raises(io.DataContractError, match=r"'ltt' has units 's', expected 'm'"):
        io.read_dataset(path, units={"ltt": "m"})
    with pytest.raises(io.DataContractError, match="does not exist"):
        io.read_dataset(tmp_path / "nope.nc")


def test_unread_variables_stay_on_disk_but_keep_their_contract(tmp_path):
    """A variable the caller does not read is not loaded and its values are not checked; its
    presence, dimensions and units still are, and every variable it does read is."""
    path = tmp_path / "x.nc"
    ds = _dataset().assign(unused=(("link", "time"), np.full((2, 50), np.nan), io.cf_attrs("m", "not read")))
    ds.to_netcdf(path)  # the writer refuses NaN: written around it, as a damaged file
    with pytest.raises(io.DataContractError, match="'unused' has 100 NaN"):
        io.read_dataset(path)
    got = io.read_dataset(path, required={"unused": ("link", "time")}, units={"unused": "m"}, unread=["unused"])
    assert "unused" not in got and got["ltt"].shape == (2, 50)
    with pytest.raises(io.DataContractError, match="'unused' has units 'm', expected 's'"):
        io.read_dataset(path, units={"unused": "s"}, unread=["unused"])
    with pytest.raises(io.DataContractError, match="'unused' has dimensions"):
        io.read_dataset(path, required={"unused": ("time",)}, unread=["unused"])
    ds["ltt"][0, 3] = np.inf
    ds.to_netcdf(path)
    with pytest.raises(io.DataContractError, match="'ltt' has 1 NaN/inf"):
        io.read_dataset(path, unread=["unused"])


def test_orbit_reader_on_a_real_orbit_file(tmp_path):
    path = tmp_path / "orbits.nc"
    params = {"duration": 60.0, "fs": 5.0, "seed": 1, "orbit": {}}
    stages.run_orbits(params, path)
    ds = stages.read_orbits(path, fs=5.0, duration=60.0)
    assert ds["ltt"].shape == (6, 300)
    assert oct(os.stat(path).st_mode & 0o777) != "0o600"  # ordinary permissions, not mkstemp's
    with pytest.raises(io.DataContractError, match=r"orbits.nc: sampling rate is 5 Hz, expected 2 Hz"):
        stages.read_orbits(path, fs=2.0)
    ds.drop_vars("psi").to_netcdf(tmp_path / "nopsi.nc")
    with pytest.raises(io.DataContractError, match=r"nopsi.nc: required variable 'psi' is missing"):
        stages.read_orbits(tmp_path / "nopsi.nc")


def test_stale_temporaries_of_a_killed_write_are_removed(tmp_path):
    from tqpipe.io import atomic_target, remove_stale_temporaries, stale_temporaries

    target = tmp_path / "a.nc"
    stale = Path(atomic_target(target))  # as a kill -9 during the write would leave it
    other = Path(atomic_target(tmp_path / "b.nc"))
    keep = tmp_path / ".notes.tmp"  # not a temporary of ours: kept
    keep.write_text("x")
    assert stale_temporaries(tmp_path) == sorted([stale, other])
    fresh = Path(atomic_target(target))  # the rerun's write of a.nc removes a.nc's leftover only
    assert not stale.exists() and other.exists() and fresh.exists()
    assert remove_stale_temporaries(tmp_path) == sorted([fresh, other])
    assert stale_temporaries(tmp_path) == [] and keep.exists()
