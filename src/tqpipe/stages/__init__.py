"""Stage entry points shared by the Snakemake scripts and the ``tqpipe`` command line.

Each function takes the stage's parameters as a plain mapping (exactly what the rule passes
through ``params:``), reads its inputs with the data contract, and writes its outputs
atomically. No Snakemake here.
"""

from __future__ import annotations

import logging
import os
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .. import io
from ..physics.orbits import simulate_orbits, tdi_delays

logger = logging.getLogger(__name__)

MODES = ("symmetric", "single")
MODULATIONS = ("off", "on")

PathLike = str | os.PathLike


def run_orbits(params: Mapping[str, Any], out: PathLike, figure: PathLike | None = None,
               dpi: int = 150) -> None:
    """Orbit stage: ``results/orbits.nc`` (+ optional figure)."""
    ds = simulate_orbits(params["duration"], params["fs"], params["orbit"], params["seed"])
    io.write_dataset(ds, out, stage="orbits", title="TianQin orbits and light travel times",
                     params=params, seed=params["seed"])
    if figure is not None:
        from ..plots.orbits import plot_orbits

        try:
            plot_orbits(ds, figure, dpi=dpi)
        except BaseException:
            # both outputs or neither: a failed figure must not leave orbits.nc behind
            Path(out).unlink(missing_ok=True)
            raise


def read_orbits(path: PathLike, fs: float | None = None, duration: float | None = None, unread: tuple = ()):
    """Open an orbit product and check the variables every consumer needs (``unread``: left on
    disk, :func:`tqpipe.io.read_dataset`)."""
    return io.read_dataset(
        path,
        required={"ltt": ("link", "time"), "ltt_rate": ("link", "time"), "psi": ("mosa", "time"),
                  "ranging_bias": ("link",), "armlength": ("link", "time")},
        units={"ltt": "s", "psi": "rad", "ranging_bias": "s"},
        fs=fs, duration=duration, unread=unread,
    )


def run_noise_budget(params: Mapping[str, Any], orbits: str, jitter: str, figure: str,
                     out: str | None = None, dpi: int = 150):
    """Snakemake/CLI entry point: read the orbit and jitter products, run
    :func:`tqpipe.study.budget.noise_budget`,
    write the figure (and optionally the budget Dataset as netCDF).

    ``params`` keys: ``seed``, ``fs``, ``noise``, ``ttl``, ``instrument``, ``tdi``, optional
    ``budget_duration`` (s, default the schema's) and ``channels`` (default X, C3_12_r1).
    """
    import numpy as np

    from ..study.budget import noise_budget
    from ..plots.budget import plot_noise_budget

    orb = read_orbits(orbits, fs=params["fs"])
    jit = read_jitter(jitter, fs=params["fs"])
    sections = {k: params[k] for k in ("noise", "ttl", "instrument", "tdi", "requirement") if k in params}
    ds = noise_budget(orb, jit, sections, params["seed"], duration=params.get("budget_duration"),
                      channels=tuple(params.get("channels", ("X", "C3_12_r1"))))
    if out is not None:
        # a source disabled in the config has no curve at all: leave its case out of the file
        simulated = np.isfinite(ds["asd"]).any(dim=("channel", "frequency")).values
        ds_out = ds.isel(case=np.flatnonzero(simulated))
        has = np.isfinite(ds_out["analytic_asd"]).any(dim=("channel", "frequency"))
        stored = ds_out.assign(analytic_asd=ds_out["analytic_asd"].fillna(0.0),
                           has_analytic=("case", has.values.astype(np.int8),
                                         {"units": "1", "long_name": "1 if analytic_asd holds a model (else 0-filled)"}))
        io.write_dataset(stored, out, stage="budget", title="TDI noise budget per source", inputs=(orb, jit),
                         params=params, seed=params["seed"])
    plot_noise_budget(ds, figure, dpi=dpi)
    return ds


def _check_variant(mode: str, modulation: str) -> None:
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; expected one of {MODES}")
    if modulation not in MODULATIONS:
        raise ValueError(f"unknown modulation {modulation!r}; expected one of {MODULATIONS}")


def run_jitter(params: Mapping[str, Any], orbits: PathLike, mode: str, modulation: str,
               out: PathLike) -> None:
    """Closed-loop stage: ``results/jitter/{mode}_{modulation}.nc`` from the orbit file."""
    # imported here: common.smk imports this module to build the DAG, which needs no numba
    from ..physics.closedloop import simulate_jitter

    _check_variant(mode, modulation)
    orb = read_orbits(orbits, fs=params["fs"], duration=params["duration"])
    ds = simulate_jitter(orb["psi"], params["fs"], params["duration"], mode, modulation == "on",
                         params["closed_loop"], params["seed"])
    io.write_dataset(ds, out, stage="jitter", title=f"closed-loop jitter, {mode} mode, modulation {modulation}",
                     params={**params, "mode": mode, "modulation": modulation}, seed=params["seed"], inputs=(orb,))


def run_noise_only_jitter(params: Mapping[str, Any], orbits: PathLike, mode: str, out: PathLike) -> None:
    """Closed-loop stage, noise-only realisation: ``results/jitter/{mode}_noise_only.nc``, the
    DWS sensing noise alone through the loop of ``mode`` (what the ``corrected`` estimator
    knows about the sensing noise; its seed is derived from the run's seed and the mode)."""
    # imported here: common.smk imports this module to build the DAG, which needs no numba
    from ..physics.closedloop import noise_only_jitter

    _check_variant(mode, "off")
    orb = read_orbits(orbits, fs=params["fs"], duration=params["duration"])
    ds = noise_only_jitter(orb["psi"], params["fs"], params["duration"], mode, params["closed_loop"],
                           params["seed"])
    io.write_dataset(ds, out, stage="jitter_noise_only",
                     title=f"closed-loop jitter from the DWS sensing noise alone, {mode} mode",
                     params={**params, "mode": mode, "noise_only": True}, seed=int(ds.attrs["seed"]), inputs=(orb,))


def read_jitter(path: PathLike, fs: float | None = None, duration: float | None = None, unread: tuple = ()):
    """Open a jitter product and check the variables every consumer needs (``unread``: left on disk)."""
    names = ("dws_eta", "dws_phi", "dws_eta_measured", "dws_phi_measured", "mosa_yaw")
    return io.read_dataset(path, required={n: ("mosa", "time") for n in names},
                           units={n: "rad" for n in names}, fs=fs, duration=duration, unread=unread)


def run_jitter_figures(jitter_files: Mapping[str, PathLike], outputs: Mapping[str, PathLike],
                       dpi: int = 150) -> None:
    """Jitter figures. ``jitter_files`` maps ``"{mode}_{modulation}"`` to files; ``outputs``
    maps figure names (``timedomain``, ``asd_{mode}_{modulation}``) to PNG paths."""
    from ..plots import jitter as plots

    data = {key: read_jitter(path) for key, path in jitter_files.items()}
    for name, path in outputs.items():
        if name == "timedomain":
            plots.plot_jitter_timedomain(data["symmetric_off"], data["single_off"], path, dpi=dpi)
        elif name.startswith("asd_"):
            key = name[len("asd_"):]
            mode = key.split("_")[0]
            plot = plots.plot_jitter_double if mode == "symmetric" else plots.plot_jitter_single
            plot(data[key], path, dpi=dpi)
        else:
            raise ValueError(f"unknown jitter figure {name!r}")


def run_measurements(params: Mapping[str, Any], orbits: PathLike, jitter: PathLike, out: PathLike) -> None:
    """Measurement stage: ``results/measurements/{mode}_{modulation}.nc``."""
    from ..physics.defects import apply_defects
    from ..physics.instrument import simulate_measurements

    orb = read_orbits(orbits, fs=params["fs"], duration=params["duration"])
    jit = read_jitter(jitter, fs=params["fs"], duration=params["duration"])
    ds = simulate_measurements(orb, jit, params["noise"], params["ttl"], params["instrument"], params["seed"])
    if "gw" in params:  # dag.params.measurement_params: only with gw.enabled (sky position resolved)
        from ..physics.gw import add_gw

        ds = add_gw(ds, orb, params["gw"])  # before the gaps: nothing is recorded there, the GW neither
    ds = apply_defects(ds, params["instrument"]["glitches"], params["instrument"]["gaps"])
    io.write_dataset(ds, out, stage="measurements", title="TianQin interferometric measurements (carrier, sideband)",
                     params=params, seed=params["seed"], inputs=(orb, jit))


#: products of the lisainstrument import (keys of ``outputs``)
IMPORT_OUTPUTS = ("orbits", "jitter", "measurements")


def run_import_lisainstrument(params: Mapping[str, Any], source: PathLike, outputs: Mapping[str, PathLike],
                              derived: Sequence[PathLike] = ()) -> None:
    """Import stage: a lisainstrument 2.x HDF5 file -> the orbit, jitter and measurement products
    (``outputs`` maps :data:`IMPORT_OUTPUTS` to paths). All three or none: every check runs
    before the first write, and a failed write removes what was already written.

    ``derived``: files and folders made from the imported products (TDI, estimates, tables,
    figures). They are removed first: whatever an earlier input made of them must not outlive a
    failed import and pass for this run's (Snakemake makes them again after a good one)."""
    import numpy as np

    from ..interop.lisainstrument import import_lisainstrument

    missing = [k for k in IMPORT_OUTPUTS if k not in outputs]
    if missing:
        raise ValueError(f"lisainstrument import: output path(s) {missing} not given")
    for path in map(Path, derived):
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink(missing_ok=True)
    products = import_lisainstrument(source, params["ttl"], int(params["delay_order"]), int(params["order"]))
    fs = float(products["orbits"].attrs["sampling_rate"])
    n = products["orbits"].sizes["time"]
    if not np.isclose(fs, params["fs"], rtol=1e-9) or not np.isclose(n / fs, params["duration"], rtol=1e-9):
        raise io.DataContractError(f"{source}: {n} samples at {fs:g} Hz ({n / fs:g} s) do not match the config "
                                   f"(fs = {params['fs']:g} Hz, duration = {params['duration']:g} s); set fs and "
                                   "duration to the file's")
    titles = {"orbits": "light travel times imported from lisainstrument",
              "jitter": "DWS angles imported from lisainstrument",
              "measurements": "interferometric measurements imported from lisainstrument"}
    written: list[Path] = []
    try:
        for key in IMPORT_OUTPUTS:
            written.append(io.write_dataset(products[key], outputs[key], stage=f"import_{key}", title=titles[key],
                                            params={**params, "source": os.path.basename(os.fspath(source))}))
    except BaseException:
        for path in written:
            path.unlink(missing_ok=True)
        raise


MEASUREMENT_VARS = ("isi_carrier", "tmi_carrier", "rfi_carrier", "isi_sideband", "tmi_sideband",
                    "rfi_sideband", "ttl_true")


def read_measurements(path: PathLike, fs: float | None = None, unread: tuple = ()):
    """Open a measurement product and check what TDI and estimation need (``unread``: left on disk)."""
    return io.read_dataset(
        path,
        required={**{v: ("mosa", "time") for v in MEASUREMENT_VARS},
                  "ttl_coefficients": ("mosa", "direction", "angle", "term"),
                  "modulation_frequency": ("mosa",)},
        units={v: "m" for v in MEASUREMENT_VARS}, fs=fs, unread=unread)


def load_tdi_catalogue(extra):
    from ..tdi import load_catalogue

    return load_catalogue(extra=list(extra)) if extra else load_catalogue()


def channel_metadata(channel: str, extra) -> dict[str, Any]:
    """``channel_paths`` and ``channel_links`` of a channel family from the catalogue files
    (entry ``channel`` or ``channel_r1``); empty for channels whose entry holds neither."""
    from ..tdi.catalogue import catalogue_metadata

    meta: dict[str, dict[str, Any]] = {}
    for path in [None, *list(extra)]:
        meta.update(catalogue_metadata(path))
    entry = meta.get(channel) or meta.get(f"{channel}_r1") or {}
    out: dict[str, Any] = {}
    if "paths" in entry:
        out["channel_paths"] = str(entry["paths"])
    if "links" in entry:
        out["channel_links"] = int(entry["links"])
    return out


def run_tdi_stage(params: Mapping[str, Any], orbits: PathLike, measurements: PathLike, out: PathLike) -> None:
    """TDI stage: ``results/tdi/{mode}_{modulation}.nc`` (clock-corrected and uncorrected)."""
    from ..tdi import TdiSettings, run_tdi

    cfg = params["tdi"]
    meas = read_measurements(measurements, fs=params["fs"])
    orb = read_orbits(orbits, fs=params["fs"])
    ltt = tdi_delays(orb, meas["time"].values, cfg["use_ranging_bias"])
    ds = run_tdi(meas, ltt, params["fs"], cfg["channels"], TdiSettings.from_config(cfg),
                 catalogue=load_tdi_catalogue(cfg["catalogue_extra"]))
    io.write_dataset(ds, out, stage="tdi", title="TDI channels (clock-corrected and uncorrected)",
                     params=params, seed=int(meas.attrs.get("seed", -1)), inputs=(orb, meas))


def read_tdi(path: PathLike, fs: float | None = None, unread: tuple = ()):
    return io.read_dataset(path, required={"tdi": ("channel", "time"), "tdi_uncorrected": ("channel", "time")},
                           units={"tdi": "m", "tdi_uncorrected": "m"}, fs=fs, unread=unread)


#: input files of the estimation stage (``noise_only`` when :func:`tqpipe.dag.variants.estimate_reads_noise_only`)
ESTIMATE_INPUTS = ("orbits", "jitter", "measurements", "tdi")
_JITTER_UNREAD = ("sc_roll", "sc_pitch", "sc_yaw", "mosa_yaw", "torque_sc_roll", "torque_sc_pitch", "torque_sc_yaw",
                  "torque_mosa", "mosa_setpoint", "mosa_stroke")
#: what the estimation reads of none of its inputs: left on disk (each grows with the data length)
ESTIMATE_UNREAD = {"orbits": ("position", "velocity"), "jitter": _JITTER_UNREAD, "noise_only": _JITTER_UNREAD,
                   "measurements": (*(v for v in MEASUREMENT_VARS if v != "ttl_true"), "isi_beatnote_frequency",
                                    "rfi_beatnote_frequency", "tmi_beatnote_frequency"),
                   "tdi": ("tdi_uncorrected",)}


def run_estimate(params: Mapping[str, Any], inputs: Mapping[str, PathLike], channel: str,
                 outputs: Mapping[str, PathLike], dws_bias: float = 0.0) -> None:
    """Estimation stage of one null channel: ``results/estimates/{mode}_{modulation}_{channel}_{band}.nc``
    for every band of ``outputs`` (band name -> path), sharing the regressors between the bands
    (:func:`run_estimates` of that channel alone)."""
    run_estimates(params, inputs, {channel: outputs}, dws_bias)


def run_estimates(params: Mapping[str, Any], inputs: Mapping[str, PathLike],
                  outputs: Mapping[str, Mapping[str, PathLike]], dws_bias: float = 0.0) -> None:
    """Estimation stage of one variant's null channels: for each channel of ``outputs`` (channel
    -> band name -> path) its product of every band, one channel after the other.

    The inputs are read once, and the bound's spectra in X, Y, Z (which do not depend on the
    null channel) are computed once for all channels; every product is the one a job of its
    channel alone writes. ``inputs`` maps :data:`ESTIMATE_INPUTS` (and ``noise_only``, the
    noise-only jitter product of the errors-in-variables prediction, the ``corrected``
    estimator and fd's EIV term) to files."""
    # imported here: common.smk imports this module to build the DAG, which needs no numba
    from ..study.channel import ChannelInputs, estimate_channel

    bands = {b for per_channel in outputs.values() for b in per_channel}
    unknown = sorted(b for b in bands if b not in params["estimation"]["bands"])
    if unknown:
        raise ValueError(f"band(s) {unknown} are not defined under estimation.bands "
                         f"(have {sorted(params['estimation']['bands'])})")
    missing = [k for k in ESTIMATE_INPUTS if k not in inputs]
    if missing:
        raise ValueError(f"estimation stage: input file(s) {missing} not given")
    fs, duration = params["fs"], params["duration"]
    noise_only = inputs.get("noise_only")
    unread = ESTIMATE_UNREAD
    data = ChannelInputs(
        read_orbits(inputs["orbits"], fs=fs, duration=duration, unread=unread["orbits"]),
        read_jitter(inputs["jitter"], fs=fs, duration=duration, unread=unread["jitter"]),
        read_measurements(inputs["measurements"], fs=fs, unread=unread["measurements"]),
        read_tdi(inputs["tdi"], fs=fs, unread=unread["tdi"]),
        None if noise_only is None else read_jitter(noise_only, fs=fs, duration=duration, unread=unread["noise_only"]))
    catalogue = load_tdi_catalogue(params["tdi"]["catalogue_extra"])
    est_cfg = {**params["estimation"], "requirement": params["requirement"]}
    sources = [d for d in (data.orbits, data.jitter, data.measurements, data.tdi, data.noise_only) if d is not None]
    shared: dict = {}
    for channel, per_band in outputs.items():
        products = estimate_channel(data, catalogue, channel, list(per_band), est_cfg, params["tdi"], dws_bias, shared)
        # search-found channels: their path string and link count travel with the product
        meta = channel_metadata(channel, params["tdi"]["catalogue_extra"])
        for band, out in per_band.items():
            products[band].attrs.update(meta)
            io.write_dataset(products[band], out, stage="estimate",
                             title=f"TTL estimation from {channel} ({band}) and subtraction in X, Y, Z",
                             params={**params, "channel": channel, "band": band, "dws_bias": dws_bias},
                             seed=params["seed"], inputs=sources)
        del products


def read_estimate(path: PathLike):
    return io.read_dataset(path, required={"estimate": ("param",), "truth": ("param",),
                                           "residual_asd": ("channel", "frequency"),
                                           "requirement_asd": ("channel", "frequency")})


def run_sensitivity(params: Mapping[str, Any], entries, paths, csv_out: PathLike, md_out: PathLike,
                    figure: PathLike, dpi: int = 150) -> None:
    """``results/sensitivity.csv``, ``sensitivity.md`` and ``figures/sensitivity.png`` from the
    estimates of every sweep point (``entries``: (point, stem) pairs in the order of ``paths``)."""
    from ..study import sensitivity
    from ..study.keys import Key
    from ..study.sweep import Point

    entries = [tuple(e) for e in entries]
    if len(entries) != len(paths):
        raise ValueError(f"run_sensitivity: {len(entries)} entries for {len(paths)} estimate files")
    pts = {label: Point(label, p["parameter"], p["value"], p["factor"], tuple(map(tuple, p["overrides"])))
           for label, p in params["points"].items()}
    estimates: dict[str, dict] = {}
    for (label, stem), path in zip(entries, paths):
        key = Key.parse(stem, params["channels"], params["bands"])
        estimates.setdefault(label, {})[key] = read_estimate(path)
    io.write_text(csv_out, sensitivity.sensitivity_csv(estimates, pts))
    io.write_text(md_out, sensitivity.sensitivity_markdown(estimates, pts, params["durations"]))
    sensitivity.plot_sensitivity(sensitivity.claim_variant_series(estimates, pts), figure, dpi=dpi)
