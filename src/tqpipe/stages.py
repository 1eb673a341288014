"""Stage entry points shared by the Snakemake scripts and the ``tqpipe`` command line.

Each function takes the stage's parameters as a plain mapping (exactly what the rule passes
through ``params:``), reads its inputs with the data contract, and writes its outputs
atomically. No Snakemake here.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

from . import io
from .orbits import simulate_orbits

MODES = ("symmetric", "single")
MODULATIONS = ("off", "on")

PathLike = str | os.PathLike


def orbit_params(config: Mapping[str, Any]) -> dict:
    """The part of a validated config that the orbit stage depends on."""
    return {"duration": config["duration"], "fs": config["fs"], "seed": config["seed"],
            "orbit": dict(config["orbit"])}


def run_orbits(params: Mapping[str, Any], out: PathLike, figure: PathLike | None = None,
               dpi: int = 150) -> None:
    """Orbit stage: ``results/orbits.nc`` (+ optional figure)."""
    ds = simulate_orbits(params["duration"], params["fs"], params["orbit"], params["seed"])
    io.write_dataset(ds, out, stage="orbits", title="TianQin orbits and light travel times",
                     params=params, seed=params["seed"])
    if figure is not None:
        from .plots.orbits import plot_orbits

        plot_orbits(ds, figure, dpi=dpi)


def read_orbits(path: PathLike, fs: float | None = None, duration: float | None = None):
    """Open an orbit product and check the variables every consumer needs."""
    return io.read_dataset(
        path,
        required={"ltt": ("link", "time"), "ltt_rate": ("link", "time"), "psi": ("mosa", "time"),
                  "ranging_bias": ("link",), "armlength": ("link", "time")},
        units={"ltt": "s", "psi": "rad", "ranging_bias": "s"},
        fs=fs, duration=duration,
    )


def jitter_params(config: Mapping[str, Any]) -> dict:
    """The part of a validated config that the closed-loop stage depends on."""
    return {"duration": config["duration"], "fs": config["fs"], "seed": config["seed"],
            "closed_loop": dict(config["closed_loop"])}


def _check_variant(mode: str, modulation: str) -> None:
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; expected one of {MODES}")
    if modulation not in MODULATIONS:
        raise ValueError(f"unknown modulation {modulation!r}; expected one of {MODULATIONS}")


def run_jitter(params: Mapping[str, Any], orbits: PathLike, mode: str, modulation: str,
               out: PathLike) -> None:
    """Closed-loop stage: ``results/jitter/{mode}_{modulation}.nc`` from the orbit file."""
    from .closedloop import simulate_jitter

    _check_variant(mode, modulation)
    orb = read_orbits(orbits, fs=params["fs"], duration=params["duration"])
    ds = simulate_jitter(orb["psi"], params["fs"], params["duration"], mode, modulation == "on",
                         params["closed_loop"], params["seed"])
    io.write_dataset(ds, out, stage="jitter", title=f"closed-loop jitter, {mode} mode, modulation {modulation}",
                     params={**params, "mode": mode, "modulation": modulation}, seed=params["seed"])


def read_jitter(path: PathLike, fs: float | None = None, duration: float | None = None):
    """Open a jitter product and check the variables every consumer needs."""
    names = ("dws_eta", "dws_phi", "dws_eta_measured", "dws_phi_measured", "mosa_yaw")
    return io.read_dataset(path, required={n: ("mosa", "time") for n in names},
                           units={n: "rad" for n in names}, fs=fs, duration=duration)


def run_jitter_figures(jitter_files: Mapping[str, PathLike], outputs: Mapping[str, PathLike],
                       dpi: int = 150) -> None:
    """Jitter figures. ``jitter_files`` maps ``"{mode}_{modulation}"`` to files; ``outputs``
    maps figure names (``timedomain``, ``asd_{mode}_{modulation}``) to PNG paths."""
    from .plots import jitter as plots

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
