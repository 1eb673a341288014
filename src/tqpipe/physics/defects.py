r"""Data defects the config injects into the measurements: readout glitches and gaps.

Glitches (``instrument.glitches``): each one is a pulse of optical path added to the
inter-satellite interferometer of one MOSA, carrier and sideband alike (both beams share the
path), so the clock correction, which reads their difference, does not see it:

.. math:: g(t) = A \sin^2\!\big(\pi (t - t_0)/d\big), \quad t_0 \le t < t_0 + d,

peak amplitude A (m), full duration d (s), start :math:`t_0` (s, on the time coordinate). A
cos²-shaped pulse has no step, so what it adds is where it is; the local-power self-check
of the estimates sees it (:func:`tqpipe.estimation.selfcheck.glitch_ratio`).

Gaps (``instrument.gaps``): nothing is recorded in ``[start, start + length)``. The
interferometric measurements are zero there and the product carries ``valid`` (time), 0 in
the gaps; the simulation itself runs through them (the spacecraft and their loops do not
stop), so the data after a gap are what they would have been. ``ttl_true`` (the simulation's
truth, not a measurement) is left whole.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import xarray as xr

from ..gaps import gap_mask

log = logging.getLogger(__name__)

#: the measurements a gap removes and (their ISI subset) a glitch enters
INTERFEROMETERS = ("isi_carrier", "tmi_carrier", "rfi_carrier", "isi_sideband", "tmi_sideband", "rfi_sideband")
GLITCH_VARIABLES = ("isi_carrier", "isi_sideband")


def glitch_pulse(t: np.ndarray, time: float, amplitude: float, duration: float) -> np.ndarray:
    """The cos² pulse of one glitch on the times ``t`` (zero outside it)."""
    t = np.asarray(t, dtype=float)
    phase = (t - float(time)) / float(duration)
    inside = (phase >= 0) & (phase < 1)
    return np.where(inside, float(amplitude) * np.sin(np.pi * np.where(inside, phase, 0.0)) ** 2, 0.0)


def apply_defects(ds: xr.Dataset, glitches: Sequence[Mapping[str, Any]], gaps: Sequence[Mapping[str, Any]]
                  ) -> xr.Dataset:
    """The measurement product with the glitches added and the gaps cut (unchanged when both are empty)."""
    if not glitches and not gaps:
        return ds
    ds = ds.copy()
    t = ds["time"].values
    for g in glitches:
        pulse = glitch_pulse(t, g["time"], g["amplitude"], g["duration"])
        if not pulse.any():
            raise ValueError(f"instrument.glitches: the pulse at {g['time']!r} s lies outside the measurements "
                             f"({t[0]:g} to {t[-1]:g} s)")
        k = list(ds["mosa"].values).index(str(g["mosa"]))
        for name in GLITCH_VARIABLES:  # new arrays: the input product stays as it was
            values = ds[name].values.copy()
            values[k] += pulse
            ds[name] = ds[name].copy(data=values)
        log.info("glitch of %g m over %g s at %g s on MOSA %s", g["amplitude"], g["duration"], g["time"], g["mosa"])
    if gaps:
        valid = gap_mask(t, [(g["start"], g["length"]) for g in gaps])
        for name in INTERFEROMETERS:
            ds[name] = ds[name].where(xr.DataArray(valid, dims="time"), 0.0)
        ds["valid"] = ("time", valid.astype(np.int8), {"units": "1", "long_name": "1 where data were recorded, "
                                                       "0 in a gap (instrument.gaps)"})
        log.info("gaps: %d of %d samples not recorded", int((~valid).sum()), valid.size)
    return ds
