"""GW stage: ``results/gw.csv`` from the signal-bearing products of one variant (config ``gw:``).

The measurement stage added the signal (:func:`tqpipe.physics.gw.add_gw`); this stage repeats
the estimate of ``gw.report`` with and without it in one job (:func:`tqpipe.study.gw.compare`).
No Snakemake here.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

import numpy as np

from .. import io
from . import PathLike, load_tdi_catalogue, read_jitter, read_measurements, read_orbits, read_tdi

logger = logging.getLogger(__name__)

#: input files of the GW stage (``noise_only`` too when the estimators read it)
GW_INPUTS = ("orbits", "jitter", "measurements", "tdi")


def check_signal(measurements, gw_cfg: Mapping[str, Any], path: PathLike) -> None:
    """The measurement product carries the configured source (it was made with ``gw.enabled``)."""
    gb = gw_cfg["galactic_binary"]
    if "gw_frequency" not in measurements.attrs:
        raise io.DataContractError(f"{path}: the measurements carry no GW signal (made with gw.enabled false?)")
    for key in ("frequency", "amplitude", "inclination", "polarization", "initial_phase", "longitude", "latitude"):
        have = float(measurements.attrs[f"gw_{key}"])
        if not np.isclose(have, float(gb[key]), rtol=1e-12, atol=0.0):
            raise io.DataContractError(f"{path}: its GW has {key} = {have!r}, the config gw.galactic_binary.{key} "
                                       f"= {gb[key]!r}")


def run_gw(params: Mapping[str, Any], inputs: Mapping[str, PathLike], out: PathLike) -> None:
    """``results/gw.csv``: ``params`` from :func:`tqpipe.dag.params.gw_params`, ``inputs`` maps
    :data:`GW_INPUTS` (and ``noise_only``) to the products of the variant ``gw.report``."""
    from ..study import gw as study_gw
    from ..study.channel import ChannelInputs

    missing = [k for k in GW_INPUTS if k not in inputs]
    if missing:
        raise ValueError(f"gw stage: input file(s) {missing} not given")
    fs, duration = params["fs"], params["duration"]
    data = ChannelInputs(read_orbits(inputs["orbits"], fs=fs, duration=duration),
                         read_jitter(inputs["jitter"], fs=fs, duration=duration),
                         read_measurements(inputs["measurements"], fs=fs), read_tdi(inputs["tdi"], fs=fs),
                         None if inputs.get("noise_only") is None else
                         read_jitter(inputs["noise_only"], fs=fs, duration=duration))
    check_signal(data.measurements, params["gw"], inputs["measurements"])
    rep = params["gw"]["report"]
    cmp = study_gw.compare(data, load_tdi_catalogue(params["tdi"]["catalogue_extra"]), params["gw"], None,
                           {**params["estimation"], "requirement": params["requirement"]}, params["tdi"],
                           variant=f"{rep['mode']}_{rep['modulation']}_{rep['channel']}_{rep['band']}")
    io.write_text(out, study_gw.gw_csv(cmp))
