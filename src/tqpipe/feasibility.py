r"""Cramér–Rao feasibility of the requirement: the bound residual in X of each estimate, and the table of all.

In an estimate job (:func:`bound_spectra`) the Fisher covariance of each fit is turned into
the residual it implies in X (:mod:`tqpipe.estimation.bound`): the estimation-error term,
built as K model series with the covariance's square-root weights through the same TDI
evaluation as the fitted models, and the sensing-noise floor, the true coefficients times the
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
from .spectra import tdi_asd

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class BoundInputs:
    """What the bound series need, shared by every covariance of one estimate job."""

    combination: Any          # the η-level channel the requirement is on (X)
    measured: tuple           # (eta, phi) measured DWS angles, each (6, n)
    true: tuple               # (eta, phi) true angles, each (6, n)
    dt: np.ndarray            # t - drift epoch (s), (n,)
    delays: Any               # DelayModel of the data's TDI
    order: int                # Lagrange order of the TDI
    prefilter: Any            # phasemeter filter the measurements carry (or None)
    truth: np.ndarray         # (48,) true coefficients


def bound_spectra(inputs: BoundInputs, covariances: Mapping[str, np.ndarray],
                  window: Mapping[str, tuple[np.ndarray, slice]], fs: float,
                  asd_kw: Mapping[str, float]) -> dict[str, Any]:
    """PSDs of the bound residual in the channel for each covariance, on the window's common range.

    ``window`` is the series the achieved residual is aligned with (e.g. the true TTL and the
    data in X): the bound series are cut to the same common range. Returns ``{"frequency",
    "floor": floor PSD, "error": {key: error PSD}}``.
    """
    keys = list(covariances)
    weights = [crb.bound_weights(covariances[k]) for k in keys]
    stacked = np.concatenate(weights, axis=0)
    (eta_m, phi_m), (eta_t, phi_t) = inputs.measured, inputs.true
    err = estimation.build_regressors(inputs.combination, eta_m, phi_m, inputs.dt, inputs.delays, inputs.order,
                                      weights=stacked, prefilter=inputs.prefilter)
    floor = estimation.build_regressors(inputs.combination, eta_m - eta_t, phi_m - phi_t, inputs.dt, inputs.delays,
                                        inputs.order, weights=inputs.truth, prefilter=inputs.prefilter)
    common = align({**window, "bound_error": err, "bound_floor": floor})[0]
    f, floor_asd = tdi_asd(common["bound_floor"][0], fs, **asd_kw)
    _, err_asd = tdi_asd(common["bound_error"], fs, **asd_kw)
    out, start = {}, 0
    for k, w in zip(keys, weights):
        out[k] = np.sum(err_asd[start: start + w.shape[0]] ** 2, axis=0)
        start += w.shape[0]
    log.info("bound spectra of %s: %d model series", keys, stacked.shape[0])
    return {"frequency": f, "floor": floor_asd**2, "error": out}


def bound_summary(error_psd: np.ndarray, floor_psd: np.ndarray, requirement: np.ndarray,
                  requirement_flat: np.ndarray, duration: float) -> dict[str, float]:
    """Bound residual ratios in both conventions and the days each needs."""
    asd = crb.bound_asd(error_psd, floor_psd)
    return {"bound_residual_ratio": float(np.max(asd / requirement)),
            "bound_residual_ratio_flat": float(np.max(asd / requirement_flat)),
            "floor_ratio_flat": float(np.max(np.sqrt(floor_psd) / requirement_flat)),
            "days_to_requirement": crb.days_to_requirement(error_psd, floor_psd, requirement, duration),
            "days_to_requirement_flat": crb.days_to_requirement(error_psd, floor_psd, requirement_flat, duration)}


#: columns of results/feasibility.csv
COLUMNS = ("mode", "modulation", "channels", "band", "band_hz", "duration", "bound_residual_ratio",
           "bound_residual_ratio_flat", "floor_ratio_flat", "days_to_requirement", "days_to_requirement_flat",
           "achieved_estimator", "achieved_residual_ratio_flat")


def feasibility_rows(estimates: Mapping[Any, xr.Dataset]) -> list[dict[str, str]]:
    """One row per estimate product and bound it stores (a whole-band bound shared by the band
    products of one channel appears once). Keys need ``mode``, ``modulation``, ``channel``,
    ``band`` attributes and ``bias`` (DWS-bias checks are left out)."""
    rows, seen = [], set()
    for key, ds in estimates.items():
        if getattr(key, "bias", False) or "bound" not in ds.coords:
            continue
        for b in ds["bound"].values:
            b = str(b)
            band_label = key.band if b == "band" else b
            ident = (key.mode, key.modulation, key.channel, band_label)
            if ident in seen:
                continue
            seen.add(ident)
            sel = ds.sel(bound=b)
            rows.append({
                "mode": key.mode, "modulation": key.modulation, "channels": str(sel["bound_channels"].values),
                "band": band_label, "band_hz": f"{float(sel['bound_band_low'].values):.6g}-"
                                               f"{float(sel['bound_band_high'].values):.6g}",
                "duration": f"{float(ds.attrs['bound_duration']):.6g}",
                **{c: f"{float(sel[c].values):.6g}" for c in COLUMNS[6:11]},
                "achieved_estimator": str(sel["bound_estimator"].values),
                "achieved_residual_ratio_flat": f"{float(sel['achieved_residual_ratio_flat'].values):.6g}"})
    rows.sort(key=lambda r: (r["mode"], r["modulation"], r["channels"], r["band"]))
    return rows


def feasibility_csv(estimates: Mapping[Any, xr.Dataset]) -> str:
    """``results/feasibility.csv`` text (header only when no product carries a bound)."""
    lines = [",".join(COLUMNS)]
    lines += [",".join(row[c] for c in COLUMNS) for row in feasibility_rows(estimates)]
    return "\n".join(lines) + "\n"
