r"""The ``tdi`` stage: measurements Dataset + orbit delays -> TDI channels Dataset.

Reads (contract in ``docs/stages.md``) ``isi_carrier``, ``tmi_carrier``, ``rfi_carrier`` (mosa, time) in m and,
for the clock correction, ``isi_sideband`` and ``rfi_sideband`` (mosa, time) m,
``isi_beatnote_frequency``, ``rfi_beatnote_frequency`` and optionally
``tmi_beatnote_frequency`` ((mosa,) or (mosa, time), Hz, signed recorded rates) and
``modulation_frequency`` (mosa) Hz.  Each channel is evaluated from the carriers in one
pass (η composed into the channel, one interpolation per chain), the clock correction
from the sidebands; both are cut to their common valid range.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from .. import gaps, labels
from ..steplog import step
from .catalogue import DEFAULT_CHANNELS, load_catalogue
from .clock import ClockInputs, check_validity, clock_correction
from .combination import Combination
from .delays import DelayModel
from .evaluate import evaluate
from .intervar import on_carriers

log = logging.getLogger(__name__)

_CARRIERS = {"isi": "isi_carrier", "tmi": "tmi_carrier", "rfi": "rfi_carrier"}
_CLOCK_VARS = ("isi_sideband", "isi_beatnote_frequency", "rfi_beatnote_frequency", "modulation_frequency")


def _mosa_rows(ds: xr.Dataset, var: str) -> dict[str, np.ndarray]:
    da = ds[var]
    if "mosa" not in da.dims:
        raise ValueError(f"measurements: variable {var!r} has no 'mosa' dimension (dims {da.dims})")
    mosas = [str(m) for m in da["mosa"].values]
    missing = [m for m in labels.MOSAS if m not in mosas]
    if missing:
        raise ValueError(f"measurements: variable {var!r} lacks MOSAs {missing}")
    da = da.transpose("mosa", ...)
    return {m: np.asarray(da.sel(mosa=m).values, dtype=float) for m in labels.MOSAS}


@dataclass(frozen=True)
class TdiSettings:
    """How :func:`run_tdi` evaluates the channels (the ``tdi`` config section's numbers).

    ``order`` is the odd Lagrange order of the signal interpolation, ``delay_order`` that of
    the delays; ``clock_correction`` is ``"auto"`` (correct when sideband inputs are
    present, else ``tdi`` equals ``tdi_uncorrected`` and the attribute says so), ``"on"``
    (required; missing inputs or a channel failing the validity condition raise) or
    ``"off"``; ``reduce_modulation`` uses the RFI sidebands to remove right-MOSA modulation
    noise (``docs/clock.md``).
    """

    order: int = 31
    delay_order: int = 5
    clock_correction: str = "auto"
    reduce_modulation: bool = False

    def __post_init__(self) -> None:
        if self.clock_correction not in ("auto", "on", "off"):
            raise ValueError(f"tdi.clock_correction must be 'auto', 'on' or 'off', got {self.clock_correction!r}")

    @classmethod
    def from_config(cls, tdi: Mapping[str, Any]) -> "TdiSettings":
        """From a validated ``tdi`` config section."""
        return cls(order=int(tdi["order"]), delay_order=int(tdi["delay_order"]),
                   clock_correction=str(tdi["clock_correction"]), reduce_modulation=bool(tdi["reduce_modulation"]))


def run_tdi(measurements: xr.Dataset, ltt: np.ndarray, fs: float,
            channels: Sequence[str] = DEFAULT_CHANNELS, settings: TdiSettings = TdiSettings(), *,
            catalogue: dict[str, Combination] | None = None) -> xr.Dataset:
    r"""TDI channels, clock-corrected (``tdi``) and uncorrected (``tdi_uncorrected``).

    Parameters
    ----------
    measurements
        Dataset with the variables listed in the module docstring, ``time`` coordinate.
    ltt
        Delays used by TDI (orbit ``ltt`` + ranging biases), (6, n) in ``labels.LINKS``
        order, on the measurement time grid [s].
    fs
        Sampling rate [Hz]; must match the ``time`` coordinate.
    channels
        Catalogue names (``catalogue``, default the shipped catalogue).
    settings
        Interpolation orders and clock correction (:class:`TdiSettings`).

    Returns
    -------
    Dataset with ``tdi`` and ``tdi_uncorrected`` (channel, time) in m, ``time`` of the
    valid range, ``clock_correction_valid`` (channel), and attributes recording the cut.
    """
    ltt = np.asarray(ltt, dtype=float)
    t = _check_grid(measurements, ltt, fs)
    dm = DelayModel(ltt, fs, delay_order=settings.delay_order)
    cat = load_catalogue() if catalogue is None else catalogue
    unknown = [c for c in channels if c not in cat]
    if unknown:
        raise ValueError(f"unknown TDI channels {unknown}; catalogue has {sorted(cat)}")
    meas = _carrier_rows(measurements)
    clk_inputs = _clock_inputs(measurements, meas, settings)
    raw, corr, valid = _evaluate(channels, cat, meas, clk_inputs, dm, settings)
    ds = _dataset(channels, raw, corr, valid, t, settings, clk_inputs is not None)
    if "valid" in measurements:
        ds = _with_gaps(ds, measurements["valid"].values.astype(bool), [cat[c] for c in channels], ltt, fs, settings)
    return ds


def _with_gaps(ds: xr.Dataset, recorded: np.ndarray, combinations: Sequence[Combination], ltt: np.ndarray,
               fs: float, settings: TdiSettings) -> xr.Dataset:
    """The TDI product of gapped measurements: a sample is ``valid`` where every measurement
    sample its stencil can touch was recorded, and zero elsewhere.

    A channel reads its measurements at most ``L`` delays away (``L`` the longest operator chain
    of the combination on the carriers, delays up to the largest light travel time, forward or
    back) and the Lagrange stencil reaches ``order // 2 + 1`` samples beyond; the mask is
    widened by that on both sides (one mask for all channels: the longest reach)."""
    chain = max(on_carriers(c).max_chain_length() for c in combinations)
    reach = int(np.ceil(chain * float(np.max(ltt)) * fs)) + settings.order // 2 + settings.delay_order + 2
    valid = gaps.dilated(recorded, reach, reach)[int(ds.attrs["valid_start_index"]): int(ds.attrs["valid_stop_index"])]
    if not valid.any():
        raise ValueError("measurements: the gaps, widened by the TDI stencil, leave no valid TDI sample")
    ds = ds.copy()
    for name in ("tdi", "tdi_uncorrected"):
        ds[name] = ds[name].where(xr.DataArray(valid, dims="time"), 0.0)
    ds["valid"] = ("time", valid.astype(np.int8), {"units": "1", "long_name": "1 where every measurement the "
                                                   "channel reads was recorded; 0 in a gap widened by the TDI stencil"})
    ds.attrs["gap_reach_samples"] = reach
    log.info("gaps: %d of %d TDI samples invalid (stencil reach %d samples)", int((~valid).sum()), valid.size, reach)
    return ds


def _check_grid(measurements: xr.Dataset, ltt: np.ndarray, fs: float) -> np.ndarray:
    """The measurement times, checked to be sampled at ``fs`` and to match the delays' shape."""
    if "time" not in measurements.coords:
        raise ValueError("measurements: no 'time' coordinate")
    t = np.asarray(measurements["time"].values, dtype=float)
    n = t.size
    if n > 1:
        spacing = np.diff(t)
        if not np.allclose(spacing, 1.0 / fs, rtol=1e-9, atol=1e-12):
            raise ValueError(f"measurements: time coordinate is not sampled at fs={fs} Hz "
                             f"(steps {spacing.min():.9g}…{spacing.max():.9g} s)")
    if ltt.shape != (6, n):
        raise ValueError(f"ltt must be shaped (6, {n}) (links {labels.LINKS} x the measurement time grid), "
                         f"got {ltt.shape}")
    return t


def _carrier_rows(measurements: xr.Dataset) -> dict[str, np.ndarray]:
    """The carriers by TDI name (``isi_12``, ...)."""
    meas: dict[str, np.ndarray] = {}
    for kind, var in _CARRIERS.items():
        if var not in measurements:
            raise ValueError(f"measurements: required variable {var!r} is missing")
        for m, v in _mosa_rows(measurements, var).items():
            meas[f"{kind}_{m}"] = v
    return meas


def _clock_inputs(measurements: xr.Dataset, meas: dict[str, np.ndarray], settings: TdiSettings
                  ) -> ClockInputs | None:
    """The clock correction's inputs, None when it is not applied; adds the sidebands it
    reads to ``meas`` (``isi_sb_12``, and ``rfi_sb_12`` to reduce the modulation noise)."""
    mode = settings.clock_correction
    have_clock = all(v in measurements for v in _CLOCK_VARS)
    if mode == "on" and not have_clock:
        missing = [v for v in _CLOCK_VARS if v not in measurements]
        raise ValueError(f"clock correction requested but measurements lack {missing}")
    if not (mode == "on" or (mode == "auto" and have_clock)):
        return None
    for m, v in _mosa_rows(measurements, "isi_sideband").items():
        meas[f"isi_sb_{m}"] = v
    if settings.reduce_modulation:
        if "rfi_sideband" not in measurements:
            raise ValueError("reduce_modulation needs 'rfi_sideband'")
        for m, v in _mosa_rows(measurements, "rfi_sideband").items():
            meas[f"rfi_sb_{m}"] = v
    return ClockInputs(
        isi_frequency=_mosa_rows(measurements, "isi_beatnote_frequency"),
        rfi_frequency=_mosa_rows(measurements, "rfi_beatnote_frequency"),
        tmi_frequency=(_mosa_rows(measurements, "tmi_beatnote_frequency")
                       if "tmi_beatnote_frequency" in measurements else None),
        modulation_frequency=_mosa_rows(measurements, "modulation_frequency"))


def _evaluate(channels: Sequence[str], cat: Mapping[str, Combination], meas: Mapping[str, np.ndarray],
              clk_inputs: ClockInputs | None, dm: DelayModel, settings: TdiSettings
              ) -> tuple[dict[str, tuple], dict[str, tuple], dict[str, bool]]:
    """Each channel on the carriers, its clock correction (channels passing the validity
    condition) and whether it passes: (values, valid slice) per channel."""
    order = settings.order
    raw, corr, valid = {}, {}, {}
    for name in channels:
        comb = cat[name]
        with step(log, f"channel {name}"):
            raw[name] = evaluate(on_carriers(comb).with_name(name), meas, dm, None, order)
        ok = check_validity(comb)
        valid[name] = bool(ok)
        if clk_inputs is not None:
            if not ok:
                if settings.clock_correction == "on":
                    raise ValueError(f"channel {name} fails the clock validity condition: {'; '.join(ok.problems)}")
                continue
            with step(log, f"clock correction of {name}"):
                corr[name] = clock_correction(comb, meas, clk_inputs, dm, None, order,
                                              reduce_modulation=settings.reduce_modulation)
    return raw, corr, valid


def _dataset(channels: Sequence[str], raw: Mapping[str, tuple], corr: Mapping[str, tuple],
             valid: Mapping[str, bool], t: np.ndarray, settings: TdiSettings, do_clock: bool) -> xr.Dataset:
    """The channels on their common valid range, corrected (``tdi``) and not."""
    order, delay_order = settings.order, settings.delay_order
    n = t.size
    slices = [s for _, s in raw.values()] + [s for _, s in corr.values()]
    start = max(s.start for s in slices)
    stop = min(s.stop for s in slices)
    if stop <= start:
        raise ValueError("TDI channels have no common valid range")
    unc = np.empty((len(channels), stop - start))
    cor = np.empty_like(unc)
    for k, name in enumerate(channels):
        v, s = raw[name]
        unc[k] = v[start - s.start: stop - s.start]
        if name in corr:
            c, cs = corr[name]
            cor[k] = unc[k] - c[start - cs.start: stop - cs.start]
        else:
            cor[k] = unc[k]
    applied = "applied" if do_clock else ("off" if settings.clock_correction == "off" else "not applied (no sideband inputs)")
    coords = {
        "channel": ("channel", list(channels), {"units": "1", "long_name": "TDI combination (catalogue name)"}),
        "time": ("time", t[start:stop], {"units": "s", "long_name": "time of the TDI sample (reception at the reference spacecraft)"}),
    }
    data = {
        "tdi": (("channel", "time"), cor, {"units": "m", "long_name": "TDI channel, clock-noise corrected (optical path length)"}),
        "tdi_uncorrected": (("channel", "time"), unc, {"units": "m", "long_name": "TDI channel without clock-noise correction"}),
        "clock_correction_valid": (("channel",), np.array([valid[c] for c in channels], dtype=np.int8),
                                   {"units": "1", "long_name": "1 if the channel passes the clock-correction validity condition"}),
    }
    attrs = {
        "unit": "m",
        "interpolation": f"Lagrange order {order} (signals), {delay_order} (delays)",
        "lagrange_order": int(order),
        "delay_order": int(delay_order),
        "valid_start_index": int(start),
        "valid_stop_index": int(stop),
        "samples_cut_start": int(start),
        "samples_cut_end": int(n - stop),
        "clock_correction": applied,
        "modulation_reduction": int(bool(settings.reduce_modulation)),
        "sign_convention": "tqpipe/pytdi (eta_ij = D_ij p_j - p_i); catalogue polynomials are the paper's negated",
    }
    return xr.Dataset(data_vars=data, coords=coords, attrs=attrs)
