r"""Cramér–Rao feasibility of the requirement: the bound residual in X of each estimate, and the table of all.

In an estimate job (:func:`bounds`) the Fisher covariance of each fit is turned into
the residual it implies in X (:mod:`tqpipe.estimation.bound`): the estimation-error term,
the summed PSD of the K model series W·R of the covariance's square-root weights W with the
channel's 48 regressors R (the regressors the fitted models are θ·R of), tr(C S) with S their
cross-spectral matrices, and the sensing-noise floor, the true coefficients times the
measured-minus-true angles through X. Both go through the product's ASD estimator on the same
common time range as the achieved residual, so bound and achieved residual compare bin by bin.

:func:`feasibility_rows` collects what the estimate products store into
``results/feasibility.csv``: one row per variant, channel and bound (the fit band's own, and
the whole-band ``fd`` fit's when it ran).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from . import estimation
from .estimation import bound as crb
from .estimation.subtract import align
from .io import cf_attrs
from .spectra import tdi_asd, tdi_cross_psd

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class BoundInputs:
    """What the bound series need, shared by every covariance of one estimate job."""

    combination: Any          # the η-level channel the requirement is on (X)
    regressors: tuple         # (R, slice): its 48 regressors of the measured angles (build_regressors)
    measured: tuple           # (eta, phi) measured DWS angles, each (6, n)
    true: tuple               # (eta, phi) true angles, each (6, n)
    dt: np.ndarray            # t - drift epoch (s), (n,)
    delays: Any               # DelayModel of the data's TDI
    order: int                # Lagrange order of the TDI
    prefilter: Any            # phasemeter filter the measurements carry (or None)
    truth: np.ndarray         # (48,) true coefficients


@dataclass(frozen=True)
class Bound:
    """The Cramér–Rao residual of one fit in the channel, on the product's frequency grid."""

    error_asd: np.ndarray     # estimation-error term at the fitted data length
    floor_asd: np.ndarray     # sensing noise injected with the true coefficients
    asd: np.ndarray           # both
    summary: dict             # bound_summary(...)


def bounds(inputs: BoundInputs, covariances: Mapping[str, np.ndarray],
           window: Mapping[str, tuple[np.ndarray, slice]], fs: float, asd_kw: Mapping[str, float],
           requirements: tuple[np.ndarray, np.ndarray]) -> dict[str, Bound]:
    """The bound of every fit in ``covariances`` (key -> Fisher covariance).

    ``window`` is the series the achieved residual is aligned with (e.g. the true TTL and the
    data in X): the bound series are cut to the same common range, and their ASDs use the
    same estimator, so the bound's frequency grid is the product's. ``requirements`` are the
    requirement ASDs in the two conventions (NSF through the channel, flat) on that grid.
    """
    (eta_m, phi_m), (eta_t, phi_t) = inputs.measured, inputs.true
    floor = estimation.build_regressors(inputs.combination, eta_m - eta_t, phi_m - phi_t, inputs.dt, inputs.delays,
                                        inputs.order, weights=inputs.truth, prefilter=inputs.prefilter)
    common = align({**window, "bound_floor": floor})[0]
    _, floor_asd = tdi_asd(common["bound_floor"][0], fs, **asd_kw)
    # the error term of a covariance C is Σ_k PSD(w_k·R) with W^T W = C: tr(C S) with S the
    # cross-spectral matrices of the regressors R in the channel, transformed once for all C
    regs, sl = inputs.regressors
    rows = align({**window, "bound_regressors": (regs, sl)})[0]["bound_regressors"]
    _, cross = tdi_cross_psd(rows, fs, **asd_kw)
    del rows
    out = {}
    for key, cov in covariances.items():
        w = crb.bound_weights(cov)
        # tr(C S) >= 0 for C, S positive semi-definite; rounding may leave -0-ish values
        error_psd = np.maximum(np.einsum("pq,bpq->b", w.T @ w, cross).real, 0.0)
        summary = bound_summary(error_psd, floor_asd**2, *requirements)
        out[key] = Bound(np.sqrt(error_psd), floor_asd, crb.bound_asd(error_psd, floor_asd**2), summary)
        log.info("bound %s: %.3g x flat requirement (floor %.3g)", key, summary["bound_residual_ratio_flat"],
                 summary["floor_ratio_flat"])
    return out


def bound_summary(error_psd: np.ndarray, floor_psd: np.ndarray, requirement: np.ndarray,
                  requirement_flat: np.ndarray) -> dict[str, float]:
    """Bound residual ratios in both conventions, and the floor's alone."""
    asd = crb.bound_asd(error_psd, floor_psd)
    return {"bound_residual_ratio": float(np.max(asd / requirement)),
            "bound_residual_ratio_flat": float(np.max(asd / requirement_flat)),
            "floor_ratio_flat": float(np.max(np.sqrt(floor_psd) / requirement_flat))}


@dataclass(frozen=True)
class ProductBound:
    """A bound as an estimate product stores it, with what it is compared to."""

    bound: Bound
    band: tuple[float, float]  # Hz, the data the Fisher matrix is built on
    channels: str              # null channels of the fit
    estimator: str             # the achieved residual's estimator
    achieved: np.ndarray       # its residual ASD in the same channel (X)
    duration: float            # fitted data length (s) the error term belongs to


def bound_variables(bounds: Mapping[str, ProductBound], requirement_flat: np.ndarray) -> tuple[dict, dict]:
    """Coordinates and variables of the ``bound`` block of an estimate product (``docs/stages.md``)."""
    keys = list(bounds)
    if not keys:
        return {}, {}
    coords = {"bound": ("bound", keys, cf_attrs("1", "Cramer-Rao bound: of this band's fit ('band') or of fd's"))}
    one = [bounds[k] for k in keys]

    def scalar(name: str) -> np.ndarray:
        return np.array([b.bound.summary[name] for b in one])

    data = {
        "bound_residual_asd": (("bound", "frequency"), np.array([b.bound.asd for b in one]),
                               cf_attrs("m Hz-1/2", "Cramer-Rao residual in X: Fisher error term and sensing-noise floor")),
        "bound_error_asd": (("bound", "frequency"), np.array([b.bound.error_asd for b in one]),
                            cf_attrs("m Hz-1/2", "estimation-error term of the bound (falls as 1/sqrt(T))")),
        "bound_floor_asd": (("frequency",), one[0].bound.floor_asd,
                            cf_attrs("m Hz-1/2", "true coefficients x (measured - true) DWS angles through X")),
        "bound_band_low": (("bound",), np.array([b.band[0] for b in one]), cf_attrs("Hz", "low edge of the fitted data")),
        "bound_band_high": (("bound",), np.array([b.band[1] for b in one]), cf_attrs("Hz", "high edge of the fitted data")),
        "bound_channels": (("bound",), np.array([b.channels for b in one]), cf_attrs("1", "null channels of the fit")),
        "bound_estimator": (("bound",), np.array([b.estimator for b in one]),
                            cf_attrs("1", "estimator of the achieved residual compared with the bound")),
        "bound_duration": (("bound",), np.array([b.duration for b in one]),
                           cf_attrs("s", "fitted data length the error term belongs to")),
        "achieved_residual_ratio_flat": (("bound",), np.array([float(np.max(b.achieved / requirement_flat))
                                                               for b in one]),
                                         cf_attrs("1", "max achieved residual in X / flat requirement")),
    }
    for name, what in (("bound_residual_ratio", "max bound / requirement (NSF through X)"),
                       ("bound_residual_ratio_flat", "max bound / flat requirement in X"),
                       ("floor_ratio_flat", "max floor / flat requirement in X")):
        data[name] = (("bound",), scalar(name), cf_attrs("1" if "ratio" in name else "d", what))
    return coords, data


#: columns of results/feasibility.csv
COLUMNS = ("mode", "modulation", "channels", "band", "band_hz", "duration", "bound_residual_ratio",
           "bound_residual_ratio_flat", "floor_ratio_flat", "days_to_requirement", "days_to_requirement_flat",
           "achieved_estimator", "achieved_residual_ratio_flat")


def product_days(ds: xr.Dataset, bound: str, flat: bool = True) -> float:
    """Days of data at which ``bound`` of an estimate product meets the requirement (flat or
    NSF through X), from its stored spectra; inf where the sensing-noise floor alone reaches it
    (which is why the products store spectra, not days: a product holds no inf)."""
    sel = ds.sel(bound=bound)
    req = ds["requirement_flat_asd" if flat else "requirement_asd"].values
    return crb.days_to_requirement(sel["bound_error_asd"].values ** 2, ds["bound_floor_asd"].values ** 2, req,
                                   float(sel["bound_duration"]))


@dataclass(frozen=True)
class BoundRecord:
    """One bound an estimate product stores, read back as numbers."""

    bound: str                 # "band" or "fd"
    label: str                 # the product's band name for "band", else the bound's name
    channels: str
    band: tuple[float, float]
    duration: float
    ratio: float               # bound / (0.3 pm x NSF through X)
    ratio_flat: float          # bound / flat 0.3 pm
    floor_ratio_flat: float
    days: float                # to the NSF requirement (inf: never)
    days_flat: float           # to the flat requirement
    estimator: str             # of the achieved residual
    achieved_ratio_flat: float


def bound_records(ds: xr.Dataset) -> list[BoundRecord]:
    """The bounds of an estimate product (none without fd)."""
    if "bound" not in ds.coords:
        return []
    out = []
    for b in (str(v) for v in ds["bound"].values):
        sel = ds.sel(bound=b)
        out.append(BoundRecord(
            b, str(ds.attrs["band"]) if b == "band" else b, str(sel["bound_channels"].values),
            (float(sel["bound_band_low"]), float(sel["bound_band_high"])), float(sel["bound_duration"]),
            float(sel["bound_residual_ratio"]), float(sel["bound_residual_ratio_flat"]), float(sel["floor_ratio_flat"]),
            product_days(ds, b, flat=False), product_days(ds, b), str(sel["bound_estimator"].values),
            float(sel["achieved_residual_ratio_flat"])))
    return out


def feasibility_rows(estimates: Mapping[Any, xr.Dataset]) -> list[dict[str, str]]:
    """One row per estimate product and bound it stores (a whole-band bound shared by the band
    products of one channel appears once). Keys need ``mode``, ``modulation``, ``channel``
    attributes and ``bias`` (DWS-bias checks are left out)."""
    rows, seen = [], set()
    for key, ds in estimates.items():
        if getattr(key, "bias", False):
            continue
        for r in bound_records(ds):
            ident = (key.mode, key.modulation, key.channel, r.label)
            if ident in seen:
                continue
            seen.add(ident)
            values = (r.duration, r.ratio, r.ratio_flat, r.floor_ratio_flat, r.days, r.days_flat)
            rows.append({"mode": key.mode, "modulation": key.modulation, "channels": r.channels, "band": r.label,
                         "band_hz": f"{r.band[0]:.6g}-{r.band[1]:.6g}",
                         **{c: f"{v:.6g}" for c, v in zip(COLUMNS[5:11], values)},
                         "achieved_estimator": r.estimator, "achieved_residual_ratio_flat": f"{r.achieved_ratio_flat:.6g}"})
    rows.sort(key=lambda r: (r["mode"], r["modulation"], r["channels"], r["band"]))
    return rows


def feasibility_csv(estimates: Mapping[Any, xr.Dataset]) -> str:
    """``results/feasibility.csv`` text (header only when no product carries a bound)."""
    lines = [",".join(COLUMNS)]
    lines += [",".join(row[c] for c in COLUMNS) for row in feasibility_rows(estimates)]
    return "\n".join(lines) + "\n"
