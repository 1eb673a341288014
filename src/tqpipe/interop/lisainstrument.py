"""Import a lisainstrument 2.x measurement file (HDF5) into tqpipe's orbit, jitter and measurement contracts.

The file is read with h5py only (lisainstrument is not imported). What is mapped, the unit
conversions and the signs are tabulated in ``docs/lisainstrument.md``; in short:

* lisainstrument writes beatnote *frequency* fluctuations (Hz) and angular *rates* (rad/s).
  tqpipe works in phase as optical path length (m) and angles (rad). Both are integrated in
  time with the trapezoid rule, and frequencies are scaled by λ = c / ``central_freq``:
  ``isi_carrier = λ ∫ sci_carrier_fluctuations dt`` (same for TMI, RFI = ``ref_*`` and the
  upper sidebands ``*_usb_fluctuations``), ``dws_*_measured = ∫ sci_dws_* dt``.
* lisainstrument's TTL (``ttl_coeffs_local_*`` / ``ttl_coeffs_distant_*``, m/rad) is a path
  length: the beam's frequency gets −ν/c × C × rate, so in tqpipe's convention (TTL enters
  the ISI with weight +1) the coefficients are **negated**: C_rx,ij = −local_ij,
  C_tx,ij = −distant_ij (the distant coefficient of MOSA ji acts on the beam it emits,
  received by ij after D_ij, as tqpipe's ρ_TX,ji). Tested in
  ``tests/test_lisainstrument_import.py``.
* light travel times: a cubic least-squares fit of ``mprs`` over the run (removes ranging
  noise; clock offsets are refused).
* true angles (``dws_eta``, ``dws_phi``) and ``mosa_yaw``: the physics-rate
  ``mosa_total_jitter_*`` and ``mosa_jitter_phis`` of a ``keep_all=True`` file, passed through
  the file's own anti-aliasing taps (``aafilter_coeffs``, applied causally as lisainstrument
  does) and decimated, then integrated.

Errors name the file and the missing dataset or metadata item (:class:`tqpipe.io.DataContractError`).
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Mapping
from typing import Any

import numpy as np
import xarray as xr

from .. import labels
from ..constants import C
from ..physics.instrument import ANGLES, DIRECTIONS, TERMS, drift_epoch, rho
from ..io import DataContractError, cf_attrs
from ..tdi.delays import DelayModel
from ..tdi.evaluate import apply_polynomial

log = logging.getLogger(__name__)

#: lisainstrument interferometer names -> tqpipe's
INTERFEROMETERS = {"sci": "isi", "tmi": "tmi", "ref": "rfi"}
#: datasets (one sub-dataset per MOSA) every import needs
REQUIRED_DATASETS = (
    *(f"debug/{ifo}_{beam}_fluctuations" for ifo in INTERFEROMETERS for beam in ("carrier", "usb")),
    "sci_dws_etas", "sci_dws_phis", "mprs",
    # physics-rate truth, written with export_hdf5(..., keep_all=True)
    "debug/mosa_total_jitter_etas", "debug/mosa_total_jitter_phis", "debug/mosa_jitter_phis",
)
REQUIRED_METADATA = ("dt", "size", "t0", "central_freq", "physics_upsampling", "aafilter_coeffs", "mosa_angles",
                     "clock_asds", "clock_offsets", "clock_freqoffsets", "clock_freqlindrifts",
                     "clock_freqquaddrifts", "ttl_file", "modulation_freqs", *(
                         f"ttl_coeffs_{side}_{angle}s" for side in ("local", "distant") for angle in ANGLES))
#: degree of the least-squares polynomial fitted to the pseudo-ranges
LTT_FIT_DEGREE = 3
#: lisainstrument's side of the TTL -> tqpipe's direction (index into DIRECTIONS)
TTL_SIDES = {"local": 0, "distant": 1}
#: tqpipe coefficient = TTL_SIGN × lisainstrument coefficient (path length vs ISI term)
TTL_SIGN = -1.0


def _fail(path: os.PathLike | str, what: str) -> DataContractError:
    return DataContractError(f"{path}: not an importable lisainstrument 2.x file: {what}")


def integrate(rate: np.ndarray, fs: float) -> np.ndarray:
    """Trapezoid-rule time integral along the last axis, 0 at the first sample (a linear,
    time-invariant operator: it commutes with constant delays and with every FIR)."""
    rate = np.asarray(rate, dtype=float)
    out = np.zeros_like(rate)
    out[..., 1:] = np.cumsum(0.5 * (rate[..., 1:] + rate[..., :-1]), axis=-1) / fs
    return out


def causal_decimate(x: np.ndarray, taps: np.ndarray, k: int, size: int) -> np.ndarray:
    """lisainstrument's anti-aliasing and downsampling of physics-rate series:
    y[j] = Σ_m h[m] x[k j − m] (causal, zero before the first sample), ``size`` outputs."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    full = np.stack([np.convolve(row, taps)[: row.size] for row in x])
    return full[:, : k * size: k]


class LisaFile:
    """The datasets and metadata of one lisainstrument 2.x HDF5 file, checked on opening."""

    def __init__(self, path: str | os.PathLike) -> None:
        try:
            import h5py
        except ImportError as exc:  # pragma: no cover - h5py is a dependency
            raise DataContractError("importing lisainstrument files needs h5py (pip install h5py)") from exc
        self.path = os.fspath(path)
        if not os.path.exists(self.path):
            raise DataContractError(f"{self.path}: file does not exist")
        try:
            handle = h5py.File(self.path, "r")
        except OSError as exc:
            raise _fail(self.path, f"cannot be read as HDF5 ({exc})") from exc
        self._h5 = handle
        version = str(handle.attrs.get("version_format", handle.attrs.get("version", "")))
        if not version.startswith("2."):
            self.close()
            raise _fail(self.path, f"attribute 'version_format' is {version or 'missing'!r}, expected 2.x")
        if "metadata_json" not in handle.attrs:
            self.close()
            raise _fail(self.path, "attribute 'metadata_json' is missing")
        self.meta: dict[str, Any] = json.loads(handle.attrs["metadata_json"])
        self.version = version
        missing_md = [k for k in REQUIRED_METADATA if k not in self.meta]
        missing = [d for d in REQUIRED_DATASETS if any(f"{d}/{m}" not in handle for m in labels.MOSAS)]
        if missing or missing_md:
            self.close()
            parts = ([f"missing dataset(s) {missing}"] if missing else []) + (
                [f"missing metadata {missing_md}"] if missing_md else [])
            hint = " (the physics-rate jitter needs export_hdf5(..., keep_all=True))" if any(
                d.startswith("debug/mosa_") for d in missing) else ""
            raise _fail(self.path, "; ".join(parts) + hint)

    def close(self) -> None:
        self._h5.close()

    def __enter__(self) -> LisaFile:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def mosas(self, name: str, size: int | None = None) -> np.ndarray:
        """(6, n) of dataset ``name`` in tqpipe's MOSA order; scalars are broadcast to ``size``."""
        rows = []
        for m in labels.MOSAS:
            v = np.asarray(self._h5[f"{name}/{m}"][()], dtype=float)
            rows.append(np.full(size, float(v)) if v.ndim == 0 and size is not None else v)
        out = np.stack(rows)
        if not np.all(np.isfinite(out)):
            raise _fail(self.path, f"dataset {name!r} holds NaN/inf")
        return out

    def refuse_unsupported(self) -> None:
        """Clock noise/offsets (the importer does not map the clock-correction inputs) and
        time-varying TTL coefficients are refused, naming the metadata item."""
        md = self.meta
        for key in ("clock_asds", "clock_offsets", "clock_freqoffsets", "clock_freqlindrifts", "clock_freqquaddrifts"):
            vals = md[key]
            if not isinstance(vals, dict) or any(float(v) != 0.0 for v in vals.values()):
                raise _fail(self.path, f"metadata {key!r} = {vals!r}: clock noise and clock offsets are not "
                            "supported (simulate with clock_asds=0 and zero clock offsets/drifts)")
        if md["ttl_file"] is not None or any(md[f"ttl_coeffs_{s}_{a}s"] is None for s in TTL_SIDES for a in ANGLES):
            raise _fail(self.path, "time-varying TTL coefficients (ttl_file) are not supported")


def ttl_coefficients(meta: Mapping[str, Any]) -> np.ndarray:
    """tqpipe's (mosa, direction, angle, term) coefficients from lisainstrument's metadata
    (constant term = TTL_SIGN × local/distant coefficient, drift 0)."""
    out = np.zeros((len(labels.MOSAS), len(DIRECTIONS), len(ANGLES), len(TERMS)))
    for side, d in TTL_SIDES.items():
        for a, angle in enumerate(ANGLES):
            values = meta[f"ttl_coeffs_{side}_{angle}s"]
            for k, m in enumerate(labels.MOSAS):
                out[k, d, a, 0] = TTL_SIGN * float(values[m])
    return out


def light_travel_times(mprs: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(ltt, ltt_rate, max |mprs − fit|) from a polynomial fit of the pseudo-ranges over the run."""
    x = (t - t.mean()) / max(float(np.ptp(t)), 1.0)
    fits = [np.polynomial.Polynomial.fit(x, row, LTT_FIT_DEGREE, domain=[-1, 1]) for row in mprs]
    ltt = np.stack([f(x) for f in fits])
    rate = np.stack([f.deriv()(x) for f in fits]) / max(float(np.ptp(t)), 1.0)
    return ltt, rate, float(np.abs(mprs - ltt).max())


def _time_coord(t: np.ndarray) -> dict:
    return {"time": ("time", t, cf_attrs("s", "lisainstrument measurement time (t0 + n dt)"))}


def _mosa_coord() -> dict:
    return {"mosa": ("mosa", list(labels.MOSAS), cf_attrs("1", "MOSA label ij: on spacecraft i pointing to j"))}


def import_lisainstrument(path: str | os.PathLike, ttl_cfg: Mapping[str, Any],
                          delay_order: int = 5, order: int = 41) -> dict[str, xr.Dataset]:
    """Orbit, jitter and measurement Datasets (keys ``orbits``, ``jitter``, ``measurements``)
    of a lisainstrument 2.x file. ``ttl_cfg`` gives ``magnitude`` (the prior bound the
    estimator's σ/prior check uses) and ``drift_epoch``; ``delay_order``/``order`` are the
    Lagrange orders of the TX delay in ``ttl_true``."""
    with LisaFile(path) as lf:
        lf.refuse_unsupported()
        md = lf.meta
        n, fs = int(md["size"]), 1.0 / float(md["dt"])
        k = int(md["physics_upsampling"])
        t = float(md["t0"]) + np.arange(n) / fs
        lam = C / float(md["central_freq"])
        series = {}
        for ifo, name in INTERFEROMETERS.items():
            for beam, kind in (("carrier", "carrier"), ("usb", "sideband")):
                series[f"{name}_{kind}"] = lam * integrate(lf.mosas(f"debug/{ifo}_{beam}_fluctuations", n), fs)
        measured = {a: integrate(lf.mosas(f"sci_dws_{a}s"), fs) for a in ANGLES}
        taps = np.asarray(md["aafilter_coeffs"], dtype=float)
        true = {a: integrate(causal_decimate(lf.mosas(f"debug/mosa_total_jitter_{a}s"), taps, k, n), fs)
                for a in ANGLES}
        mosa_yaw = integrate(causal_decimate(lf.mosas("debug/mosa_jitter_phis"), taps, k, n), fs)
        mprs = lf.mosas("mprs", n)
        psi = np.deg2rad([float(md["mosa_angles"][m]) for m in labels.MOSAS])
        nu = np.array([float(md["modulation_freqs"][m]) for m in labels.MOSAS])
        source = {"lisainstrument_file": os.path.basename(lf.path), "lisainstrument_version_format": lf.version,
                  "lisainstrument_seed": int(md.get("seed", -1))}
    for name, arr in (*series.items(), *(("dws_" + a, v) for a, v in true.items())):
        if arr.shape[-1] != n:
            raise _fail(path, f"{name}: {arr.shape[-1]} samples, metadata 'size' says {n}")
    ltt, ltt_rate, fit_residual = light_travel_times(mprs, t)
    orbits = _orbits_dataset(t, fs, ltt, ltt_rate, psi, {**source, "ltt_fit_max_residual": fit_residual})
    jitter = _jitter_dataset(t, true, measured, mosa_yaw, source)
    meas = _measurements_dataset(t, fs, series, true, ltt, nu, ttl_coefficients(md), ttl_cfg,
                                 (delay_order, order), source)
    log.info("imported %s: %d samples at %g Hz, ltt fit residual %.3g s", path, n, fs, fit_residual)
    return {"orbits": orbits, "jitter": jitter, "measurements": meas}


def _orbits_dataset(t, fs, ltt, ltt_rate, psi, attrs) -> xr.Dataset:
    link = {"link": ("link", list(labels.LINKS), cf_attrs("1", "link ij: received at i, emitted by j"))}
    data = {
        "ltt": (("link", "time"), ltt, cf_attrs("s", "light travel time d_ij (cubic fit of lisainstrument mprs)")),
        "ltt_rate": (("link", "time"), ltt_rate, cf_attrs("1", "time derivative of d_ij (of the fit)")),
        "armlength": (("link", "time"), C * ltt, cf_attrs("m", "c d_ij")),
        "psi": (("mosa", "time"), np.repeat(psi[:, None], t.size, axis=1),
                cf_attrs("rad", "MOSA opening angle (lisainstrument mosa_angles, constant)")),
        "ranging_bias": (("link",), np.zeros(6), cf_attrs("s", "delay-knowledge error added for TDI (none)")),
    }
    return xr.Dataset(data, coords={**_time_coord(t), **link, **_mosa_coord()},
                      attrs={"sampling_rate": fs, "ltt_source": "mprs", "ltt_fit_degree": LTT_FIT_DEGREE, **attrs})


def _jitter_dataset(t, true, measured, mosa_yaw, attrs) -> xr.Dataset:
    data = {}
    for a in ANGLES:
        data[f"dws_{a}"] = (("mosa", "time"), true[a], cf_attrs(
            "rad", f"true DWS {a}: integral of lisainstrument mosa_total_jitter_{a}s (anti-aliased)"))
        data[f"dws_{a}_measured"] = (("mosa", "time"), measured[a], cf_attrs(
            "rad", f"measured DWS {a}: integral of lisainstrument sci_dws_{a}s"))
    data["mosa_yaw"] = (("mosa", "time"), mosa_yaw, cf_attrs("rad", "MOSA yaw jitter (integral of mosa_jitter_phis)"))
    return xr.Dataset(data, coords={**_time_coord(t), **_mosa_coord()},
                      attrs={"mode": "lisainstrument", "modulation": "off", "angles_integration": "trapezoid",
                             **attrs})


def ttl_model(coeffs: np.ndarray, eta: np.ndarray, phi: np.ndarray, ltt: np.ndarray, fs: float,
              dt: np.ndarray, orders: tuple[int, int] = (5, 41)) -> tuple[np.ndarray, slice]:
    """tqpipe's TTL in the ISI, ρ_RX,ij + D_ij ρ_TX,ji, from (mosa, direction, angle, term)
    coefficients, angles (mosa, time) rad, delays (link, time) s and dt = t − t0; returns it on
    the samples where the delay is defined, and that slice. ``orders`` = (delay, signal)
    Lagrange orders."""
    rho_rx = rho(coeffs, 0, eta, phi, dt)
    rho_tx = rho(coeffs, 1, eta, phi, dt)
    dm = DelayModel(ltt, fs, delay_order=orders[0])
    delayed, valid = [], None
    for ij in labels.LINKS:
        vals, sl = apply_polynomial({(f"D_{ij}",): 1.0}, rho_tx[labels.MOSAS.index(labels.reverse(ij))], dm, fs,
                                    orders[1])
        delayed.append((vals, sl))
        valid = sl if valid is None else slice(max(valid.start, sl.start), min(valid.stop, sl.stop))
    ttl = np.stack([rho_rx[k, valid] + v[valid.start - sl.start: valid.stop - sl.start]
                    for k, (v, sl) in enumerate(delayed)])
    return ttl, valid


def _measurements_dataset(t, fs, series, true, ltt, nu, coeffs, ttl_cfg, orders, attrs) -> xr.Dataset:
    t0 = drift_epoch(ttl_cfg, t)
    # tqpipe's TTL model on the true angles (the test compares it with what lisainstrument injected)
    ttl, valid = ttl_model(coeffs, true["eta"], true["phi"], ltt, fs, t - t0, orders)
    long = {"carrier": "carrier (optical path length, lambda x integral of the lisainstrument frequency)",
            "sideband": "upper sideband (optical path length, lambda x integral of the lisainstrument frequency)"}
    data = {name: (("mosa", "time"), arr[:, valid], cf_attrs("m", f"{name.split('_')[0].upper()} {long[name.split('_')[1]]}"))
            for name, arr in series.items()}
    data["ttl_true"] = (("mosa", "time"), ttl, cf_attrs("m", "TTL contribution to the ISI carrier (tqpipe model, "
                                                         "imported coefficients, true angles)"))
    data["ttl_coefficients"] = (("mosa", "direction", "angle", "term"), coeffs,
                                cf_attrs("m rad-1 (constant); m rad-1 s-1 (drift)",
                                         "true TTL coefficients (minus lisainstrument's)", drift_epoch=t0))
    data["modulation_frequency"] = (("mosa",), nu, cf_attrs("Hz", "sideband modulation frequency nu_ij"))
    # the DWS readout and the beatnotes left lisainstrument's phasemeter through the same
    # filter: the regressors need none more (identity, one tap)
    data["phasemeter_filter_taps"] = (("tap",), np.ones(1), cf_attrs("1", "identity: the file is already filtered"))
    coords = {**_time_coord(t[valid]), **_mosa_coord(),
              "direction": ("direction", list(DIRECTIONS), cf_attrs("1", "TTL beam: received (rx) or transmitted (tx)")),
              "angle": ("angle", list(ANGLES), cf_attrs("1", "DWS angle: pitch (eta) or yaw (phi)")),
              "term": ("term", list(TERMS), cf_attrs("1", "TTL coefficient term: C(t) = constant + drift (t - t0)"))}
    return xr.Dataset(data, coords=coords, attrs={
        "sampling_rate": fs, "delay_order": orders[0], "laser_oversample": 1, "cut_start": int(valid.start),
        "cut_stop": int(t.size - valid.stop), "ttl_drift_epoch": t0, "ttl_magnitude": float(ttl_cfg["magnitude"]),
        "sign_convention": "LISA/pytdi: isi_ij = D_ij p_ji - p_ij (distant minus local), metres",
        "ttl_sign_vs_lisainstrument": TTL_SIGN, **attrs})
