"""Product integrity: Fletcher-32 checksums, the content hash and its check, the input hashes.

A product is corrupt when it no longer opens (truncated, overwritten), when an HDF5 chunk fails
its checksum (a flipped bit in the data) or when its content no longer matches its recorded
SHA-256 (an edited attribute); :func:`tqpipe.io.remove_corrupt_products` removes exactly those.
"""

from __future__ import annotations

import h5py
import netCDF4
import numpy as np
import pytest
import xarray as xr

from tqpipe import io


def _product(path, n: int = 4096, seed: int = 7):
    rng = np.random.default_rng(seed)
    ds = xr.Dataset(
        {"x": (("time",), rng.normal(size=n), io.cf_attrs("m", "a series")),
         "flag": (("time",), rng.normal(size=n) > 0, io.cf_attrs("1", "a boolean series")),
         "label": (("k",), np.array(["a", "bc"], dtype=object), io.cf_attrs("1", "names"))},
        coords={"time": ("time", np.arange(n) / 4.0, io.cf_attrs("s", "time"))})
    return io.write_dataset(ds, path, stage="test", title="integrity test", params={"n": n}, seed=seed)


def test_a_written_product_verifies_and_its_hash_survives_the_round_trip(tmp_path):
    path = _product(tmp_path / "p.nc")
    assert io.verify_product(path) is None
    with xr.open_dataset(path) as ds:
        assert ds.attrs[io.CONTENT_HASH] == io.content_hash(ds.load())
    with h5py.File(path) as f:  # every numeric variable carries its checksum
        assert f["x"].fletcher32 and f["time"].fletcher32


def test_the_content_hash_sees_values_attributes_and_names():
    ds = xr.Dataset({"x": (("t",), np.arange(3.0), {"units": "m"})}, attrs={"seed": 1})
    base = io.content_hash(ds)
    assert io.content_hash(ds.copy(deep=True)) == base
    changed = ds.copy(deep=True)
    changed["x"].values[1] = np.nextafter(1.0, 2.0)  # one ulp
    assert io.content_hash(changed) != base
    assert io.content_hash(ds.assign_attrs(seed=2)) != base
    assert io.content_hash(ds.rename({"x": "y"})) != base
    assert io.content_hash(ds.assign_attrs({io.CONTENT_HASH: "anything"})) == base  # the hash is not hashed


def _edit_an_attribute(path):
    with netCDF4.Dataset(path, "a") as nc:
        nc.setncattr("seed", 8)


@pytest.mark.parametrize("kind, reason", [
    ("truncate", "cannot be opened as netCDF"),
    ("overwrite", "cannot be opened as netCDF"),
    ("flip_a_data_bit", "its data cannot be read (a failed HDF5 checksum"),  # the chunk's Fletcher-32 fails
    ("edit_an_attribute", "does not match its recorded SHA-256"),
])
def test_each_kind_of_damage_is_found_and_removed(tmp_path, damage, kind, reason):
    good = _product(tmp_path / "good.nc", seed=3)
    bad = _product(tmp_path / "sub" / "bad.nc")
    (_edit_an_attribute if kind == "edit_an_attribute" else getattr(damage, kind))(bad)
    assert reason in io.verify_product(bad)
    removed = io.remove_corrupt_products(tmp_path)
    assert [p for p, _ in removed] == [bad] and reason in removed[0][1]
    assert not bad.exists() and good.exists() and io.verify_product(good) is None


def test_a_product_unchanged_since_its_check_is_not_read_again(tmp_path, monkeypatch, damage):
    _product(tmp_path / "results" / "a.nc")
    _product(tmp_path / "results" / "b.nc", seed=2)
    seen = tmp_path / "seen.json"
    calls = []
    real = io.verify_product
    monkeypatch.setattr(io, "verify_product", lambda p: calls.append(p.name) or real(p))
    assert io.remove_corrupt_products(tmp_path / "results", seen=seen) == []
    assert sorted(calls) == ["a.nc", "b.nc"]
    calls.clear()
    assert io.remove_corrupt_products(tmp_path / "results", seen=seen) == []
    assert calls == []
    damage.truncate(tmp_path / "results" / "b.nc")  # a new size: checked again, and removed
    removed = io.remove_corrupt_products(tmp_path / "results", seen=seen)
    assert calls == ["b.nc"] and [p.name for p, _ in removed] == ["b.nc"]


def test_temporaries_of_a_write_in_progress_are_left_alone(tmp_path):
    tmp = tmp_path / ".p.nc.abcdefgh.tmp"
    tmp.write_bytes(b"half a file")
    half = tmp_path / ".hidden.nc"
    half.write_bytes(b"not a product")
    assert io.remove_corrupt_products(tmp_path) == []
    assert tmp.exists() and half.exists()


def test_a_product_records_the_content_hashes_of_what_its_stage_read(tmp_path):
    first = _product(tmp_path / "first.nc")
    with xr.open_dataset(first) as ds:
        upstream = ds.load()
    out = io.write_dataset(upstream[["x"]].assign_attrs({}), tmp_path / "second.nc", stage="next", title="t",
                           inputs=(upstream,))
    with xr.open_dataset(out) as ds:
        assert ds.attrs[io.INPUT_HASHES] == f"test:{upstream.attrs[io.CONTENT_HASH]}"
        assert ds.attrs[io.CONTENT_HASH] != upstream.attrs[io.CONTENT_HASH]
