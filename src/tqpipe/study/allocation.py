r"""The DWS allocation that meets a requirement: sensing noise, coefficient magnitude and magnification.

From the Cramér–Rao bound an estimate product stores (:mod:`tqpipe.study.feasibility`), in each
channel (X, Y, Z) and frequency bin: the estimation-error PSD :math:`E(f)` at the fitted data
length :math:`T_0`, the sensing-noise floor :math:`F(f)` (true coefficients times the DWS sensing
noise through the channel) and the true TTL :math:`S(f)`. With the angular sensing noise
:math:`a = n/M` (readout noise n before the magnification M) and the coefficient magnitude |C|
scaled by :math:`s = a/a_0` and :math:`c = |C|/|C_0|`, after T days (:math:`\tau = T/T_0`):

.. math::  P_\mathrm{direct} = E/\tau + c^2 s^2 F,  \qquad
           P_\mathrm{wiener} = \frac{S' P_\mathrm{direct}}{S' + P_\mathrm{direct}},\ S' = c^2 S,

the second being the residual of the optimal linear subtraction :math:`h = S'/(S' +
P_\mathrm{direct})` that knows the whole injected spectrum. F and S scale exactly (the floor is
linear in the noise and in the coefficients, the TTL in the coefficients). E moves with s:
the measured regressors carry the sensing noise, so the Fisher matrix does. Each fd estimate
tabulates it over s (``bound_error_scaled_asd``, :meth:`ChannelSpectra.scaled_error_psd
<tqpipe.study.feasibility.ChannelSpectra.scaled_error_psd>`); without a table E is held
fixed. ``benchmarks/allocation_check.py`` checks the map by real runs at three of its points
(``docs/estimation.md#the-dws-allocation``).

Every requirement is met when, at every bin of X, Y and Z, P ≤ r². With E held fixed
:func:`allowed_scales` solves that in closed form per bin, and the allocation is the smallest
over bins and channels:

- direct, every axis: :math:`(cs)^2 \le (r^2 - E/\tau)/F`;
- wiener, sensing noise (c = 1): :math:`s^2 \le (r^2 S/(S - r^2) - E/\tau)/F` where S > r²,
  unlimited where S ≤ r²;
- wiener, magnitude (s = 1): the positive root u = c² of
  :math:`S F u^2 + (S E/\tau - r^2 (F + S)) u - r^2 E/\tau = 0`.

With a table the sensing axis is the largest s on a fine grid of the table's range where every
bin meets it (the magnitude axis stays closed-form, at s = 1).

A scale of 0 means no value meets the requirement at that length: the estimation error alone
exceeds it (a magnitude of 0 too: the error term does not shrink with the coefficients).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from .keys import Key

log = logging.getLogger(__name__)

SECONDS_PER_DAY = 86400.0

#: the claims whose test is "residual below the requirement", by the variant stem they rest on
BELOW_CLAIMS = {"single_off_C3_12_hf": "1", "symmetric_off_C3_14_hf": "4", "symmetric_on_C3_12_hf": "5"}

#: the two readings of the requirement, by the product variable of each curve
READINGS = {"per_link_nsf": "requirement_asd", "flat": "requirement_flat_asd"}

SUBTRACTIONS = ("direct", "wiener")

#: columns of results/allocation.csv
COLUMNS = ("mode", "modulation", "channels", "band", "claims", "reading", "subtraction", "days", "reachable",
           "sensing_scale", "sensing_scale_low", "sensing_at_table_edge", "dws_asd_max", "magnification_min",
           "magnitude_scale", "magnitude_max", "limiting_channel", "limiting_frequency")


@dataclass(frozen=True)
class Reference:
    """The parameters the stored bound was simulated with: the scales are relative to them."""

    dws_asd: float        # closed_loop.dws.asd, rad/Hz^1/2 before magnification
    magnification: float  # closed_loop.dws.magnification
    magnitude: float      # ttl.magnitude, m/rad

    def __post_init__(self):
        for name in ("dws_asd", "magnification", "magnitude"):
            if not float(getattr(self, name)) > 0:
                raise ValueError(f"allocation reference {name} must be positive, got {getattr(self, name)!r}")


def _sensing_direct(e: np.ndarray, f: np.ndarray, r2: np.ndarray) -> np.ndarray:
    """Largest s² per bin with e + s² f ≤ r² (inf where f = 0 and e ≤ r², 0 where e > r²)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(f > 0, (r2 - e) / f, np.where(e <= r2, np.inf, 0.0))
    return np.maximum(u, 0.0)


def allowed_scales(error_psd: np.ndarray, floor_psd: np.ndarray, ttl_psd: np.ndarray, requirement_asd: np.ndarray,
                   tau: float) -> dict[str, np.ndarray]:
    """Per bin, the largest squared scales meeting ``requirement_asd`` after ``tau`` times the
    simulated data length: ``direct`` (of c·s, any axis), ``wiener_sensing`` (of s at c = 1) and
    ``wiener_magnitude`` (of c at s = 1). All arrays the same shape (PSDs, the requirement an ASD)."""
    e, f, s = (np.asarray(x, dtype=float) for x in (error_psd, floor_psd, ttl_psd))
    r2 = np.asarray(requirement_asd, dtype=float) ** 2
    if not (e.shape == f.shape == s.shape == r2.shape):
        raise ValueError(f"error {e.shape}, floor {f.shape}, ttl {s.shape} and requirement {r2.shape} differ in shape")
    if not tau > 0:
        raise ValueError(f"tau must be positive, got {tau!r}")
    if np.any(e < 0) or np.any(f < 0) or np.any(s < 0) or np.any(r2 <= 0):
        raise ValueError("PSDs must be non-negative and the requirement positive")
    e = e / tau
    direct = _sensing_direct(e, f, r2)
    with np.errstate(divide="ignore", invalid="ignore"):
        # Wiener: S P/(S + P) <= r² <=> P <= r² S/(S - r²) where S > r²; always met where S <= r²
        target = np.where(s > r2, r2 * s / (s - r2), np.inf)
        sensing = np.where(np.isinf(target), np.inf, _sensing_direct(e, f, np.where(np.isinf(target), 1.0, target)))
        a, b, c0 = s * f, s * e - r2 * (f + s), -r2 * e
        disc = np.sqrt(b * b - 4 * a * c0)  # >= |b|: a >= 0 >= c0
        # the positive root in its cancellation-free form for either sign of b
        quad = np.where(b > 0, -2 * c0 / (b + disc), (disc - b) / (2 * a))
        root = np.where(a > 0, quad, np.where(b > 0, -c0 / b, np.inf))
    magnitude = np.where(s > 0, np.maximum(root, 0.0), np.inf)  # no TTL, nothing limits the magnitude
    return {"direct": direct, "wiener_sensing": sensing, "wiener_magnitude": magnitude}


def _limit(u: np.ndarray, channels: Sequence[str], freq: np.ndarray) -> tuple[float, str, float]:
    """(sqrt of the smallest scale², its channel, its frequency) over (channel, bin)."""
    k = int(np.argmin(u))
    i, j = np.unravel_index(k, u.shape)
    return float(np.sqrt(u[i, j])), str(channels[i]), float(freq[j])


def _interpolated_error(ds: xr.Dataset, bound: str, scales: np.ndarray) -> np.ndarray:
    """(scale, channel, bin) error PSD at ``scales``, linear between the product's tabulated sensing
    scales (clipped to their range); the error term held fixed when the product has no table."""
    scales = np.atleast_1d(np.asarray(scales, dtype=float))
    if "bound_error_scaled_asd" not in ds:
        return np.repeat(ds.sel(bound=bound)["bound_error_asd"].values[None] ** 2, scales.size, axis=0)
    grid = ds["sensing_scale"].values
    table = ds["bound_error_scaled_asd"].sel(bound=bound).values ** 2
    pos = np.clip(np.interp(np.log(scales), np.log(grid), np.arange(grid.size)), 0, grid.size - 1)
    lo = np.minimum(pos.astype(int), grid.size - 2)
    w = (pos - lo)[:, None, None]
    return table[lo] * (1 - w) + table[lo + 1] * w


def bound_psd(ds: xr.Dataset, bound: str, sensing_scale: float = 1.0, magnitude_scale: float = 1.0,
              tau: float = 1.0) -> dict[str, np.ndarray]:
    """(channel, bin) bound PSDs the map predicts at sensing scale s, magnitude scale c and ``tau``
    times the simulated length: ``direct`` E(s)/τ + c²s²F and ``wiener`` S'P/(S' + P), S' = c²S."""
    err = _interpolated_error(ds, bound, [sensing_scale])[0] / tau
    p = err + (magnitude_scale * sensing_scale) ** 2 * ds["bound_floor_asd"].values ** 2
    s_ttl = magnitude_scale**2 * ds["ttl_asd"].values ** 2
    return {"direct": p, "wiener": s_ttl * p / (s_ttl + p)}


def _tabulated_sensing(ds: xr.Dataset, bound: str, tau: float, r2: np.ndarray, wiener: bool,
                       points: int = 801) -> dict[str, Any]:
    """The sensing scales of the product's tabulated error term (``bound_error_scaled_asd``)
    that meet r² at every (channel, bin), on a fine log grid of the table's range (linear
    interpolation between its scales): the largest (``high``) and the smallest (``low``; below
    it the error term, which grows as the sensing noise falls, fails again), whether ``high`` is
    the table's top (``at_edge``: at least that), and the (channel, bin) limiting ``high``.
    ``high`` = 0 when no scale of the table meets it."""
    scales = ds["sensing_scale"].values
    fine = np.geomspace(scales[0], scales[-1], points)
    p = _interpolated_error(ds, bound, fine) / tau + fine[:, None, None] ** 2 * ds["bound_floor_asd"].values[None] ** 2
    if wiener:
        s_ttl = ds["ttl_asd"].values[None] ** 2
        p = s_ttl * p / (s_ttl + p)
    ratio = p / r2[None]
    ok = np.flatnonzero(ratio.reshape(points, -1).max(axis=1) <= 1.0)
    k = int(ok[-1]) if ok.size else 0
    i, j = np.unravel_index(int(np.argmax(ratio[k])), r2.shape)
    if not ok.size:
        return {"high": 0.0, "low": 0.0, "at_edge": 0, "limit": (int(i), int(j))}
    return {"high": float(fine[k]), "low": float(fine[ok[0]]), "at_edge": int(k == points - 1),
            "limit": (int(i), int(j))}


def product_allocation(ds: xr.Dataset, bound: str, days: float, reading: str, subtraction: str,
                       ref: Reference) -> dict[str, Any]:
    """One allocation of an estimate product's ``bound`` (``band`` or ``fd``) over X, Y, Z.

    The sensing axis (DWS noise, magnification) uses the product's error term tabulated over the
    sensing scale when it has one (``bound_error_scaled_asd``), else the error term held fixed;
    the magnitude axis holds the error term at the simulated sensing noise. The limiting channel
    and frequency are the sensing axis'."""
    if reading not in READINGS:
        raise ValueError(f"reading must be one of {sorted(READINGS)}, got {reading!r}")
    if subtraction not in SUBTRACTIONS:
        raise ValueError(f"subtraction must be one of {SUBTRACTIONS}, got {subtraction!r}")
    sel = ds.sel(bound=bound)
    tau = days * SECONDS_PER_DAY / float(sel["bound_duration"])
    r = ds[READINGS[reading]].values
    scales = allowed_scales(sel["bound_error_asd"].values ** 2, ds["bound_floor_asd"].values ** 2,
                            ds["ttl_asd"].values ** 2, r, tau)
    channels, freq = [str(c) for c in ds["channel"].values], ds["frequency"].values
    c = _limit(scales["direct" if subtraction == "direct" else "wiener_magnitude"], channels, freq)[0]
    if "bound_error_scaled_asd" in ds:
        t = _tabulated_sensing(ds, bound, tau, r**2, subtraction == "wiener")
        s, low, edge = t["high"], t["low"], t["at_edge"]
        ch, fr = channels[t["limit"][0]], float(freq[t["limit"][1]])
    else:
        s, ch, fr = _limit(scales["direct" if subtraction == "direct" else "wiener_sensing"], channels, freq)
        low, edge = 0.0, 0
    with np.errstate(divide="ignore"):
        mag_min = ref.magnification / s if s > 0 else np.inf
    return {"reachable": int(s > 0), "sensing_scale": s, "sensing_scale_low": low, "sensing_at_table_edge": edge,
            "dws_asd_max": s * ref.dws_asd, "magnification_min": mag_min, "magnitude_scale": c,
            "magnitude_max": c * ref.magnitude, "limiting_channel": ch, "limiting_frequency": fr}


def allocation_rows(estimates: Mapping[Key, xr.Dataset], ref: Reference,
                    days: Sequence[float]) -> list[dict[str, str]]:
    """Rows of ``results/allocation.csv``: each bound of each product (as ``feasibility.csv``
    lists them, DWS-bias checks left out), reading, subtraction and data length."""
    if not days or any(not float(d) > 0 for d in days):
        raise ValueError(f"requirement.allocation_days must be positive days, got {list(days)!r}")
    rows, seen = [], set()
    for key, ds in estimates.items():
        if getattr(key, "bias", False) or "bound" not in ds.coords:
            continue
        for b in (str(v) for v in ds["bound"].values):
            label = str(ds.attrs["band"]) if b == "band" else b
            ident = (key.mode, key.modulation, key.channel, label)
            if ident in seen:
                continue
            seen.add(ident)
            stem = f"{key.mode}_{key.modulation}_{key.channel}_{ds.attrs['band']}"
            head = {"mode": key.mode, "modulation": key.modulation,
                    "channels": str(ds.sel(bound=b)["bound_channels"].values), "band": label,
                    "claims": BELOW_CLAIMS.get(stem, "") if b == "band" else ""}
            for reading in READINGS:
                for sub in SUBTRACTIONS:
                    for d in days:
                        one = product_allocation(ds, b, float(d), reading, sub, ref)
                        rows.append(head | {"reading": reading, "subtraction": sub, "days": f"{float(d):.6g}"}
                                    | {k: (v if isinstance(v, str) else f"{v:.6g}") for k, v in one.items()})
    rows.sort(key=lambda r: (r["mode"], r["modulation"], r["channels"], r["band"], r["reading"], r["subtraction"],
                             float(r["days"])))
    log.info("allocation: %d rows", len(rows))
    return rows


#: data lengths (days) the allocation figure's curves are drawn at
DAYS_GRID = np.geomspace(0.25, 30.0, 25)


def allocation_curves(estimates: Mapping[Key, xr.Dataset], ref: Reference,
                      days: np.ndarray = DAYS_GRID) -> dict[str, dict[str, dict[str, dict[str, np.ndarray]]]]:
    """The whole-band (fd) bound's allocation of each channel family against data length:
    label -> reading -> subtraction -> column -> (days,) array, for the allocation figure."""
    out: dict[str, dict] = {}
    for key, ds in estimates.items():
        label = f"{key.mode}/{key.modulation} {key.channel}"
        if getattr(key, "bias", False) or "bound" not in ds.coords or "fd" not in ds["bound"].values or label in out:
            continue
        out[label] = {reading: {sub: {} for sub in SUBTRACTIONS} for reading in READINGS}
        for reading in READINGS:
            for sub in SUBTRACTIONS:
                rows = [product_allocation(ds, "fd", float(d), reading, sub, ref) for d in days]
                out[label][reading][sub] = {c: np.array([r[c] for r in rows], dtype=float)
                                            for c in ("dws_asd_max", "magnification_min", "magnitude_max")}
    return out


def allocation_csv(estimates: Mapping[Key, xr.Dataset], ref: Reference | None, days: Sequence[float]) -> str:
    """``results/allocation.csv`` text (header only when no product carries a bound, or without
    a reference: a simulation without DWS noise or TTL has nothing to allocate)."""
    lines = [",".join(COLUMNS)]
    if ref is not None:
        lines += [",".join(row[c] for c in COLUMNS) for row in allocation_rows(estimates, ref, days)]
    return "\n".join(lines) + "\n"

