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
