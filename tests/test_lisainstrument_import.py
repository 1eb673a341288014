"""Round trip through lisainstrument 2.x: simulate with known TTL coefficients, import, run tqpipe's TDI and estimation.

Oracle only (skipped where lisainstrument is absent). The mapping of signs, labels and units
is tested, not assumed: the imported ISI carrier of a TTL-only simulation must equal tqpipe's
own TTL model of the imported angles and coefficients in the fit band, and every wrong
variant of the mapping (sign, eta <-> phi, local <-> distant) must not.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

lisainstrument = pytest.importorskip("lisainstrument")
h5py = pytest.importorskip("h5py")
from scipy import signal  # noqa: E402

from tqpipe import cli, labels, stages  # noqa: E402
from tqpipe.dag import params as stage_params  # noqa: E402
from tqpipe.interop import lisainstrument as li  # noqa: E402
from tqpipe.dag.validate import build_config  # noqa: E402
from tqpipe.config import load_config  # noqa: E402
from tqpipe.io import read_dataset  # noqa: E402

pytestmark = pytest.mark.oracle
ROOT = Path(__file__).resolve().parents[1]
FS = 4.0
DURATION = 3600.0  # s: 48 coefficients at ~4 % relative σ in 0.1-1 Hz
#: lisainstrument's ttl_coeffs tuple order
ORDER = (("local", "phi"), ("distant", "phi"), ("local", "eta"), ("distant", "eta"))


def _coefficients(seed: int) -> tuple[dict[str, float], ...]:
    rng = np.random.default_rng(seed)
    return tuple({m: float(rng.uniform(-2.4e-3, 2.4e-3)) for m in labels.MOSAS} for _ in ORDER)


def _simulate(path: Path, duration: float, seed: int, keep: list[str] | None = None,
              lock: str = "N1-12") -> tuple[dict, ...]:
    """lisainstrument with static orbits, its default noises (``keep``: only those) but no
    clock noise or clock offsets; exported with the physics-rate truth. ``lock="six"``: every
    laser on its cavity (a locked laser would copy the TTL of the beam it locks to)."""
    coeffs = _coefficients(seed)
    inst = lisainstrument.Instrument(
        size=int(duration * FS), dt=1 / FS, seed=seed, orbits="static", ttl_coeffs=coeffs, lock=lock, clock_asds=0.0,
        clock_freqoffsets=0.0, clock_freqlindrifts=0.0, clock_freqquaddrifts=0.0)
    if keep is not None:
        inst.disable_all_noises(excluding=keep)
    inst.export_hdf5(str(path), overwrite=True, keep_all=True)
    return coeffs


def _config(duration: float) -> dict:
    cwd = os.getcwd()
    os.chdir(ROOT)  # the config's catalogue paths are relative to the repository
    try:
        return build_config(load_config(ROOT / "config/config.yaml", overrides={
            "duration": duration, "fs": FS, "ttl": {"magnitude": 2.4e-3},
            "tdi": {"clock_correction": "off", "channels": ["X", "Y", "Z", "C3_14_r1", "C3_14_r2", "C3_14_r3"]},
            "estimation": {"estimators": ["ls"], "combination": "joint"},
            "variants": {"modes": ["single"], "modulations": ["off"], "channels": ["C3_14"], "bands": ["hf"],
                         "dws_bias_check": {"enabled": False}},
            "sweep": {"enabled": False}, "figures": {"noise_budget": {"variants": []}}}))
    finally:
        os.chdir(cwd)


def _outputs(folder: Path) -> dict[str, Path]:
    return {"orbits": folder / "orbits.nc", "jitter": folder / "jitter" / "x.nc",
            "measurements": folder / "measurements" / "x.nc"}


@pytest.fixture(scope="module")
def ttl_only(tmp_path_factory):
    """A TTL-only simulation (angular jitter, no other noise, no DWS noise), imported."""
    folder = tmp_path_factory.mktemp("ttl_only")
    coeffs = _simulate(folder / "sim.h5", 600.0, 3, keep=["angular-jitters"], lock="six")
    return folder / "sim.h5", coeffs, li.import_lisainstrument(folder / "sim.h5", {"magnitude": 2.4e-3})


def _in_band(x: np.ndarray) -> np.ndarray:
    sos = signal.butter(8, [0.1, 1.0], btype="band", fs=FS, output="sos")
    return signal.sosfiltfilt(sos, x)[:, 400:-400]


def test_imported_isi_is_tqpipes_ttl_model_and_no_other_mapping(ttl_only):
    path, coeffs, products = ttl_only
    meas = products["measurements"]
    isi, ttl = _in_band(meas["isi_carrier"].values), _in_band(meas["ttl_true"].values)
    rel = np.std(isi - ttl, axis=1) / np.std(ttl, axis=1)
    assert rel.max() < 1e-5, rel  # measured 2.8e-8 .. 6.9e-8
    # the coefficients the file states, through the documented mapping
    with li.LisaFile(path) as lf:
        mapped = li.ttl_coefficients(lf.meta)
    for k, (side, angle) in enumerate(ORDER):
        d, a = li.TTL_SIDES[side], li.ANGLES.index(angle)
        assert np.allclose(mapped[:, d, a, 0], [-coeffs[k][m] for m in labels.MOSAS], rtol=0, atol=0)
    # every other reading of lisainstrument's conventions is rejected by its own data
    wrong = {"sign": -mapped, "eta<->phi": mapped[:, :, ::-1], "local<->distant": mapped[:, ::-1]}
    for name, c in wrong.items():
        bad = np.std(isi - _in_band(_ttl(products, c)), axis=1) / np.std(ttl, axis=1)
        assert bad.min() > 0.1, (name, bad)  # measured >= 0.53 (sign: 2.0)


def _ttl(products: dict, coeffs: np.ndarray) -> np.ndarray:
    """ttl_true recomputed with ``coeffs`` (tqpipe's model, the imported true angles and delays)."""
    orb, jit, meas = products["orbits"], products["jitter"], products["measurements"]
    t = orb["time"].values
    ttl, _ = li.ttl_model(coeffs, jit["dws_eta"].values, jit["dws_phi"].values, orb["ltt"].values, FS,
                          t - meas.attrs["ttl_drift_epoch"])
    return ttl


@pytest.fixture(scope="module")
def round_trip(tmp_path_factory):
    """Default lisainstrument noises (no clock noise), 1 h, imported; TDI and estimation by tqpipe."""
    folder = tmp_path_factory.mktemp("round_trip")
    _simulate(folder / "sim.h5", DURATION, 5)
    cfg = _config(DURATION)
    out = _outputs(folder)
    stages.run_import_lisainstrument(stage_params.import_params(cfg), folder / "sim.h5", out)
    stages.run_tdi_stage(stage_params.tdi_params(cfg), out["orbits"], out["measurements"], folder / "tdi.nc")
    stages.run_estimate(stage_params.estimate_params(cfg), {**out, "tdi": folder / "tdi.nc"}, "C3_14",
                        {"hf": folder / "estimate.nc"})
    return read_dataset(folder / "estimate.nc", required={"estimate": ("param",)})


def test_tqpipe_recovers_every_lisainstrument_coefficient_within_three_sigma(round_trip):
    est = round_trip
    pull = ((est["estimate"] - est["truth"]) / est["sigma"]).values
    constant = np.array(["_constant" in str(p) for p in est["param"].values])
    assert np.abs(est["truth"].values[constant]).min() > 0  # lisainstrument's coefficients arrived
    assert np.all(est["truth"].values[~constant] == 0)  # constant coefficients: no drift injected
    assert np.abs(pull).max() < 3.0, pull  # measured 2.47 (48 parameters, seed 5)
    assert 0.6 < pull.std() < 1.5, pull.std()  # measured 1.10: σ is calibrated, not inflated
    assert int(est.attrs["fit_ok"]) == 1, est.attrs["failed_checks"]
    # no noise-only loop simulation behind an imported file: no errors-in-variables prediction
    assert np.isnan(est.attrs["predicted_projection"]) and "imported" in est.attrs["predicted_projection_note"]
    assert "eiv_predicted_estimate" not in est
    # the estimate resolves the coefficients: σ is a few % of their size
    assert np.median(est["sigma"].values[constant] / np.abs(est["truth"].values[constant])) < 0.1


def test_a_flipped_sign_fails_the_recovery(round_trip):
    est = round_trip
    pull = ((est["estimate"] + est["truth"]) / est["sigma"]).values  # truth read with the other sign
    assert np.abs(pull).max() > 10  # measured 76


def _bad_files(tmp_path: Path, ttl_only) -> dict[str, tuple[Path, str]]:
    good = ttl_only[0]
    missing = tmp_path / "missing.h5"
    missing.write_bytes(good.read_bytes())
    with h5py.File(missing, "a") as f:
        del f["debug/sci_carrier_fluctuations"]
    text = tmp_path / "notes.h5"
    text.write_text("not an HDF5 file\n")
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["isi_carrier_fluctuations"] = np.zeros(10)
    clock = tmp_path / "clock.h5"
    clock.write_bytes(good.read_bytes())
    with h5py.File(clock, "a") as f:
        meta = json.loads(f.attrs["metadata_json"])
        meta["clock_asds"] = {"1": 6.32e-14, "2": 6.32e-14, "3": 6.32e-14}
        f.attrs["metadata_json"] = json.dumps(meta)
    return {"missing": (missing, "debug/sci_carrier_fluctuations"), "text": (text, "cannot be read as HDF5"),
            "foreign": (foreign, "version_format"), "clock": (clock, "clock_asds")}


@pytest.mark.parametrize("case", ["missing", "text", "foreign", "clock"])
def test_a_bad_file_fails_naming_file_and_dataset_and_leaves_nothing(tmp_path, ttl_only, case, capsys):
    path, what = _bad_files(tmp_path, ttl_only)[case]
    out = _outputs(tmp_path / "results")
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        code = cli.main(["import", "lisainstrument", str(path), "--config", str(ROOT / "config/config.yaml"),
                         "--out", str(out["measurements"]), "--orbits-out", str(out["orbits"]),
                         "--jitter-out", str(out["jitter"])])
    finally:
        os.chdir(cwd)
    err = capsys.readouterr().err
    assert code == 2
    assert str(path) in err and what in err, err
    assert not (tmp_path / "results").exists() or not any(p.is_file() for p in (tmp_path / "results").rglob("*"))


def test_a_config_that_does_not_match_the_file_is_refused_before_writing(tmp_path, ttl_only):
    out = _outputs(tmp_path)
    # products an earlier input made: a failed import must not leave them to pass for this run's
    stale = [tmp_path / "tdi", tmp_path / "summary.csv"]
    (stale[0] / "single_off.nc").parent.mkdir()
    (stale[0] / "single_off.nc").write_bytes(b"made from another file")
    stale[1].write_text("made from another file\n")
    with pytest.raises(ValueError, match="duration"):
        stages.run_import_lisainstrument(stage_params.import_params(_config(1200.0)), ttl_only[0], out,
                                         derived=stale)
    assert not any(p.exists() for p in [*out.values(), *stale])


def test_a_bad_file_is_refused_when_the_dag_is_built(tmp_path, ttl_only):
    from tqpipe.config import ConfigError

    garbage = tmp_path / "garbage.h5"
    garbage.write_bytes(b"\x89HDF not really" * 64)
    cases = [(_switch(garbage), "invalid config key input.lisainstrument: .*cannot be read as HDF5"),
             ({**_switch(ttl_only[0]), "duration": 300.0}, r"invalid config key duration: 300.0 does not match "
                                                           r"input.lisainstrument \(2400 samples at 4 Hz, 600 s\)")]
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        for overrides, message in cases:
            with pytest.raises(ConfigError, match=message):
                build_config(load_config(ROOT / "config/config.yaml", overrides=overrides))
    finally:
        os.chdir(cwd)


def _switch(source: Path, **extra: object) -> dict:
    overrides = {"input": {"lisainstrument": str(source)}, "duration": 600.0, "fs": FS,
                 "tdi": {"clock_correction": "off"}, "estimation": {"estimators": ["ls"], "combination": "joint"},
                 "variants": {"modes": ["single"], "modulations": ["off"], "channels": ["C3_14"], "bands": ["hf"],
                              "dws_bias_check": {"enabled": False}}}
    for key, value in extra.items():
        section, name = key.split("__")
        overrides.setdefault(section, {})[name] = value
    return overrides


@pytest.mark.parametrize("extra, key", [
    ({"variants__modes": ["single", "symmetric"]}, "variants.modes"),
    ({"tdi__clock_correction": "on"}, "tdi.clock_correction"),
    ({"estimation__estimators": ["ls", "corrected"]}, "estimation.estimators"),
    ({"input__lisainstrument": "no/such/file.h5"}, "input.lisainstrument"),
])
def test_the_config_switch_refuses_what_an_import_cannot_do(ttl_only, extra, key):
    from tqpipe.config import ConfigError

    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        with pytest.raises(ConfigError, match=re.escape(key)):
            build_config(load_config(ROOT / "config/config.yaml", overrides=_switch(ttl_only[0], **extra)))
    finally:
        os.chdir(cwd)


def test_the_config_switch_replaces_the_simulation_rules_by_the_import(workdir, snakemake, ttl_only):
    work = workdir("work")
    (work / "imported.yaml").write_text(yaml.safe_dump(_switch(ttl_only[0])))
    res = snakemake(work, "-n", "--configfile", "imported.yaml")
    assert res.returncode == 0, res.stderr[-2000:]
    jobs = set(re.findall(r"^rule (\w+):", res.stdout, flags=re.M))
    assert jobs == {"import_lisainstrument", "tdi", "estimate", "estimate_figures_single_off", "report", "all"}, jobs
