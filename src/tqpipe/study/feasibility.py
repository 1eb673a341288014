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
from scipy import linalg

from .. import estimation
from ..estimation import bound as crb
from ..estimation.subtract import add_aligned, align
from ..io import cf_attrs
from ..spectra import tdi_asd, tdi_cross_psd
from . import reuse

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class BoundInputs:
    """What the bound series need, shared by every covariance of one estimate job."""

    combinations: Mapping[str, Any]   # channel -> η-level combination the requirement is on (X, Y, Z)
    regressors: Mapping[str, tuple]   # channel -> (R, slice): its 48 regressors of the measured angles
    measured: tuple           # (eta, phi) measured DWS angles, each (6, n)
    true: tuple               # (eta, phi) true angles, each (6, n)
    dt: np.ndarray            # t - drift epoch (s), (n,)
    delays: Any               # DelayModel of the data's TDI
    order: int                # Lagrange order of the TDI
    prefilter: Any            # phasemeter filter the measurements carry (or None)
    truth: np.ndarray         # (48,) true coefficients


def sensing_scales(low: float, high: float, points: int) -> np.ndarray:
    """The sensing-noise scales s (angular sensing noise over the simulated one) the error term
    is tabulated at (``estimation.bound_sensing_scales``), log-spaced with s = 1 exactly among them."""
    if not (0 < low <= 1 <= high) or points < 3 or points % 2 == 0:
        raise ValueError(f"estimation.bound_sensing_scales: need 0 < low <= 1 <= high and an odd number of points "
                         f"(at least 3), got low={low!r}, high={high!r}, points={points!r}")
    half = points // 2
    return np.concatenate([np.geomspace(low, 1.0, half + 1)[:-1], [1.0], np.geomspace(1.0, high, half + 1)[1:]])


@dataclass(frozen=True)
class Bound:
    """The Cramér–Rao residual of one fit in each channel, on the product's frequency grid."""

    error_asd: np.ndarray     # (channel, bin) estimation-error term at the fitted data length
    floor_asd: np.ndarray     # (channel, bin) sensing noise injected with the true coefficients
    asd: np.ndarray           # both
    summary: dict             # bound_summary(...)
    #: (scale, channel, bin) the error term at each of the sensing ``scales`` (None: not available)
    scaled_error_asd: np.ndarray | None = None
    scales: np.ndarray | None = None


class ChannelSpectra:
    """The spectra the bounds and the residual's σ of one estimate job are built from, per
    channel (X, Y, Z), each computed when first asked for: a run without fd needs the
    cross-spectra of the channels where a ratio peaks only, and no floor.

    ``window`` is the series the achieved residual is aligned with (e.g. the true TTL, the
    data and the fitted models in X, Y, Z): the bound series are cut to the same common range
    and use the same estimator, so the bound's frequency grid is the product's.

    ``shared``: a dict that keeps the spectra for the other null channels estimated on the same
    inputs (:func:`tqpipe.stages.run_estimates` keeps one per job): X, Y, Z and their regressors
    do not depend on the null channel, so the spectra are stored under a key of everything else
    they depend on (the window's ranges, the estimator, the truth, which pass) and computed once.
    """

    def __init__(self, inputs: BoundInputs, window: Mapping[str, tuple[np.ndarray, slice]], fs: float,
                 asd_kw: Mapping[str, float], with_noise: bool = False, shared: dict | None = None):
        self.inputs, self.window, self.fs, self.asd_kw = inputs, window, fs, dict(asd_kw)
        #: the sensing-noise spectra will be asked for: the regressors' come from the same pass
        self.with_noise = with_noise
        self.channels = tuple(inputs.combinations)
        store = reuse.once(shared, self._key(), lambda: ({}, {}, {}))
        self._cross: dict[str, np.ndarray] = store[0]
        self._noise_cross: dict[str, tuple[np.ndarray, np.ndarray]] = store[1]
        self._floor: dict[str, np.ndarray] = store[2]

    def _key(self) -> tuple:
        """What the spectra depend on besides the variant's inputs: the bound series are cut to
        the window's common range (its series' lengths and valid slices, not their values)."""
        truth = self.inputs.truth
        return ("bound_spectra", reuse.window_key(self.window), self.fs, tuple(sorted(self.asd_kw.items())),
                self.with_noise, self.channels, truth.shape, truth.tobytes(), self.inputs.order)

    def cross(self, channel: str) -> np.ndarray:
        """(bin, 48, 48) co-spectral matrices of the measured regressors in ``channel``."""
        if channel not in self._cross and self.with_noise:
            self.noise_cross(channel)  # sets the regressors' block too
        if channel not in self._cross:
            # the error term of a covariance C is Σ_k PSD(w_k·R) with W^T W = C: tr(C S) with S the
            # cross-spectral matrices of the regressors R in the channel, transformed once for all C
            rows = align({**self.window, "bound_regressors": self.inputs.regressors[channel]})[0]["bound_regressors"]
            self._cross[channel] = tdi_cross_psd(rows, self.fs, **self.asd_kw)[1]
        return self._cross[channel]

    def noise_cross(self, channel: str) -> tuple[np.ndarray, np.ndarray]:
        """Co-spectral matrices (bin, 48, 48) of the sensing-noise part E of the regressors in
        ``channel`` with itself and with the measured regressors R: (S_EE, S_RE); R's own (S_RR)
        come from the same pass and are kept for :meth:`cross`."""
        if channel not in self._noise_cross:
            inputs = self.inputs
            (eta_m, phi_m), (eta_t, phi_t) = inputs.measured, inputs.true
            noise = estimation.build_regressors(inputs.combinations[channel], eta_m - eta_t, phi_m - phi_t, inputs.dt,
                                                inputs.delays, inputs.order, prefilter=inputs.prefilter)
            common = align({**self.window, "bound_regressors": inputs.regressors[channel], "bound_noise": noise})[0]
            q = common["bound_regressors"].shape[0]  # 48, more for the quadratic model
            both = np.concatenate([common["bound_regressors"], common["bound_noise"]])
            cross = tdi_cross_psd(both, self.fs, **self.asd_kw)[1]
            self._noise_cross[channel] = (cross[:, q:, q:], cross[:, :q, q:])
            self._cross.setdefault(channel, cross[:, :q, :q])
        return self._noise_cross[channel]

    def scaled_error_psd(self, covariance: np.ndarray, sensing: tuple[np.ndarray, np.ndarray],
                         scales: np.ndarray) -> np.ndarray | None:
        r"""(scale, channel, bin) error PSD at the sensing-noise scales s: :math:`\mathrm{tr}(C(s) S(s))`
        with :math:`C(s)^{-1} = C^{-1} + (s-1) X + (s^2-1) N_{ee}` (``sensing`` = (N_ee, X),
        :func:`tqpipe.estimation.frequency.sensing_normals`) and :math:`S(s) = S + (s-1)(S_{TE} +
        S_{TE}^\top) + (s^2-1) S_{EE}`, :math:`S_{TE} = S_{RE} - S_{EE}`. None when the fit has other
        than the 48 linear parameters (the quadratic model)."""
        n_ee, x = sensing
        if covariance.shape != (48, 48) or n_ee.shape != (48, 48):
            return None
        covs = _scaled_covariances(covariance, n_ee, x, scales)
        out = []
        for channel in self.channels:
            s_ee, s_re = self.noise_cross(channel)
            s_te = s_re - s_ee
            base = self.cross(channel)
            per = [np.full(base.shape[0], np.nan) if c is None else
                   np.einsum("pq,bpq->b", c, base + (s - 1) * (s_te + s_te.transpose(0, 2, 1)) + (s * s - 1) * s_ee)
                   for s, c in zip(scales, covs)]
            per = np.array(per)
            # tr(C S) >= 0 when S(s) is positive semi-definite: a clearly negative trace means the
            # extrapolated S(s) is not (left out, NaN); rounding leaves -0-ish values (set to 0)
            per = np.where(per < -1e-9 * np.nanmax(np.abs(per)), np.nan, np.maximum(per, 0.0))
            out.append(per)
        return np.stack(out, axis=1)

    def floor(self, channel: str) -> np.ndarray:
        """(bin,) ASD of the true coefficients times the measured-minus-true angles in ``channel`` (measured)."""
        if channel not in self._floor:
            self._floor[channel] = self._floor_asd(channel)
        return self._floor[channel]

    @property
    def floor_asd(self) -> np.ndarray:
        return np.array([self.floor(c) for c in self.channels])

    def error_psd(self, covariance: np.ndarray, channel: str | None = None) -> np.ndarray:
        """tr(C S) per bin: the PSD an estimate error of covariance C leaves, in ``channel``
        (bin,) or in every channel (channel, bin)."""
        if channel is None:
            return np.array([self.error_psd(covariance, c) for c in self.channels])
        w = crb.bound_weights(covariance)
        # tr(C S) >= 0 for C, S positive semi-definite; rounding may leave -0-ish values
        return np.maximum(np.einsum("pq,bpq->b", w.T @ w, self.cross(channel)), 0.0)

    def _floor_asd(self, channel: str) -> np.ndarray:
        inputs = self.inputs
        comb = inputs.combinations[channel]
        (eta_m, phi_m), (eta_t, phi_t) = inputs.measured, inputs.true
        lin, quad = inputs.truth[:48], inputs.truth[48:]  # quad: the quadratic model's (none for linear)
        if self.with_noise and not quad.size:  # θᵀ S_EE θ: the PSD of θ·E, the series below
            return np.sqrt(np.maximum(np.einsum("p,bpq,q->b", lin, self.noise_cross(channel)[0], lin), 0.0))
        floor = estimation.build_regressors(comb, eta_m - eta_t, phi_m - phi_t, inputs.dt, inputs.delays,
                                            inputs.order, weights=lin, prefilter=inputs.prefilter)
        if quad.size:  # Q·(η_m² − η_t²): the second-order signals are not linear in the noise
            meas, sl = estimation.quadratic_regressors(comb, eta_m, phi_m, inputs.delays, inputs.order, weights=quad,
                                                       prefilter=inputs.prefilter)
            true = estimation.quadratic_regressors(comb, eta_t, phi_t, inputs.delays, inputs.order, weights=quad,
                                                   prefilter=inputs.prefilter)[0]
            floor = add_aligned(floor, (meas - true, sl))
        common = align({**self.window, "bound_floor": floor, "bound_regressors": inputs.regressors[channel]})[0]
        return tdi_asd(common["bound_floor"][0], self.fs, **self.asd_kw)[1]


def _scaled_covariances(covariance: np.ndarray, n_ee: np.ndarray, x: np.ndarray,
                        scales: np.ndarray) -> list[np.ndarray | None]:
    """C(s) = (C⁻¹ + (s−1) X + (s²−1) N_ee)⁻¹ at each scale, None where that matrix is not
    positive definite (more sensing noise removed than the realisation's information holds).

    The inversions run on the unit-diagonal form D⁻¹CD⁻¹ (D² = diag C): in the units of θ the
    constants' and drifts' entries differ by ~1e10 and a plain inverse loses N."""
    d = np.sqrt(np.diag(covariance))
    if not np.all(d > 0):
        raise ValueError("covariance has non-positive diagonal entries")
    outer = np.outer(d, d)
    normal = linalg.pinvh(covariance / outer)
    out: list[np.ndarray | None] = []
    for s in scales:
        n_s = normal + ((s - 1) * x + (s * s - 1) * n_ee) * outer
        lam = linalg.eigvalsh(n_s)
        if not lam[0] > lam[-1] * n_s.shape[0] * np.finfo(float).eps:
            log.warning("bound at sensing scale %.3g: N(s) is not positive definite (smallest eigenvalue %.3g); "
                        "left out of the table", s, lam[0])
            out.append(None)
            continue
        out.append(linalg.pinvh(n_s) * outer)
    return out


def bounds(spectra: ChannelSpectra, covariances: Mapping[str, np.ndarray],
           requirements: tuple[np.ndarray, np.ndarray],
           sensing: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
           scales: np.ndarray | None = None) -> dict[str, Bound]:
    """The bound of every fit in ``covariances`` (key -> Fisher covariance) in every channel.
    ``requirements`` are the requirement ASDs (channel, bin) in the two conventions (per link x
    NSF through the channel, flat). ``sensing`` (key -> (N_ee, X), fd's): the error term is
    also tabulated over the sensing ``scales`` (:func:`sensing_scales`) for the keys it has."""
    out = {}
    for key, cov in covariances.items():
        error_psd = spectra.error_psd(cov)
        floor_psd = spectra.floor_asd**2
        summary = bound_summary(error_psd, floor_psd, *requirements, spectra.channels)
        scaled = (spectra.scaled_error_psd(cov, sensing[key], scales)
                  if sensing and key in sensing and scales is not None else None)
        out[key] = Bound(np.sqrt(error_psd), spectra.floor_asd, crb.bound_asd(error_psd, floor_psd), summary,
                         None if scaled is None else np.sqrt(scaled), None if scaled is None else scales)
        log.info("bound %s: %.3g x flat requirement in %s (floor %.3g)", key, summary["bound_residual_ratio_flat"],
                 summary["worst_channel_flat"], summary["floor_ratio_flat"])
    return out


def bound_summary(error_psd: np.ndarray, floor_psd: np.ndarray, requirement: np.ndarray,
                  requirement_flat: np.ndarray, channels: tuple[str, ...]) -> dict[str, Any]:
    """Bound residual ratios per channel in both conventions, the floor's alone, and the worst channel."""
    asd = crb.bound_asd(error_psd, floor_psd)
    per = {"bound_residual_ratio": np.max(asd / requirement, axis=-1),
           "bound_residual_ratio_flat": np.max(asd / requirement_flat, axis=-1),
           "floor_ratio": np.max(np.sqrt(floor_psd) / requirement, axis=-1),
           "floor_ratio_flat": np.max(np.sqrt(floor_psd) / requirement_flat, axis=-1)}
    out: dict[str, Any] = {f"{k}_per_channel": v for k, v in per.items()}
    out |= {k: float(v.max()) for k, v in per.items()}
    out["worst_channel"] = channels[int(np.argmax(per["bound_residual_ratio"]))]
    out["worst_channel_flat"] = channels[int(np.argmax(per["bound_residual_ratio_flat"]))]
    return out


@dataclass(frozen=True)
class ProductBound:
    """A bound as an estimate product stores it, with what it is compared to."""

    bound: Bound
    band: tuple[float, float]  # Hz, the data the Fisher matrix is built on
    channels: str              # null channels of the fit
    estimator: str             # the achieved residual's estimator
    achieved: np.ndarray       # its residual ASD in X, Y, Z (channel, bin)
    duration: float            # fitted data length (s) the error term belongs to


def bound_variables(bounds: Mapping[str, ProductBound], requirement: np.ndarray,
                    requirement_flat: np.ndarray) -> tuple[dict, dict]:
    """Coordinates and variables of the ``bound`` block of an estimate product (``docs/stages.md``);
    the requirements per link x NSF and flat are (channel, bin)."""
    keys = list(bounds)
    if not keys:
        return {}, {}
    coords = {"bound": ("bound", keys, cf_attrs("1", "Cramer-Rao bound: of this band's fit ('band') or of fd's"))}
    one = [bounds[k] for k in keys]
    bc = ("bound", "channel")

    def per_channel(name: str) -> np.ndarray:
        return np.array([b.bound.summary[f"{name}_per_channel"] for b in one])

    data = {
        "bound_residual_asd": (("bound", "channel", "frequency"), np.array([b.bound.asd for b in one]),
                               cf_attrs("m Hz-1/2", "Cramer-Rao residual: Fisher error term and sensing-noise floor")),
        "bound_error_asd": (("bound", "channel", "frequency"), np.array([b.bound.error_asd for b in one]),
                            cf_attrs("m Hz-1/2", "estimation-error term of the bound (falls as 1/sqrt(T))")),
        "bound_floor_asd": (("channel", "frequency"), one[0].bound.floor_asd,
                            cf_attrs("m Hz-1/2", "measured: true coefficients x (measured - true) DWS angles through "
                                     "the channel")),
        "bound_band_low": (("bound",), np.array([b.band[0] for b in one]), cf_attrs("Hz", "low edge of the fitted data")),
        "bound_band_high": (("bound",), np.array([b.band[1] for b in one]), cf_attrs("Hz", "high edge of the fitted data")),
        "bound_channels": (("bound",), np.array([b.channels for b in one]), cf_attrs("1", "null channels of the fit")),
        "bound_estimator": (("bound",), np.array([b.estimator for b in one]),
                            cf_attrs("1", "estimator of the achieved residual compared with the bound")),
        "bound_duration": (("bound",), np.array([b.duration for b in one]),
                           cf_attrs("s", "fitted data length the error term belongs to")),
        "achieved_residual_ratio": (bc, np.array([np.max(b.achieved / requirement, axis=-1) for b in one]),
                                    cf_attrs("1", "max achieved residual / requirement (per link x NSF)")),
        "achieved_residual_ratio_flat": (bc, np.array([np.max(b.achieved / requirement_flat, axis=-1) for b in one]),
                                         cf_attrs("1", "max achieved residual / flat requirement")),
    }
    table = _valid_table([b.bound.scaled_error_asd for b in one], one[0].bound.scales)
    if table is not None:
        coords["sensing_scale"] = ("sensing_scale", table[0],
                                   cf_attrs("1", "DWS angular sensing noise over the simulated one"))
        data["bound_error_scaled_asd"] = (("bound", "sensing_scale", "channel", "frequency"), table[1],
                                          cf_attrs("m Hz-1/2", "estimation-error term of the bound at scaled DWS "
                                                   "sensing noise (Fisher matrix and regressor spectra rescaled)"))
    for name, what in (("bound_residual_ratio", "max bound / requirement (per link x NSF through the channel)"),
                       ("bound_residual_ratio_flat", "max bound / flat requirement"),
                       ("floor_ratio", "max floor / requirement (per link x NSF through the channel)"),
                       ("floor_ratio_flat", "max floor / flat requirement")):
        data[name] = (bc, per_channel(name), cf_attrs("1", what))
    return coords, data


def _valid_table(tables: list[np.ndarray | None], scales: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(scales, (bound, scale, channel, bin) table) of the error term over the sensing scale,
    on the run of ``scales`` around s = 1 where every bound's table is finite (a product holds
    no NaN); None when a bound has none."""
    if not tables or any(t is None for t in tables):
        return None
    stacked = np.array(tables)
    finite = np.all(np.isfinite(stacked), axis=(0, 2, 3))
    one = int(np.argmin(np.abs(np.log(scales))))
    if not finite[one]:
        return None
    lo, hi = one, one
    while lo > 0 and finite[lo - 1]:
        lo -= 1
    while hi < finite.size - 1 and finite[hi + 1]:
        hi += 1
    if hi - lo < 1:
        return None
    if lo > 0 or hi < finite.size - 1:
        log.info("sensing-scale table limited to %.3g-%.3g (outside it N(s) or S(s) is not positive definite)",
                 scales[lo], scales[hi])
    return scales[lo:hi + 1], stacked[:, lo:hi + 1]


#: the rows of every bound in results/feasibility.csv: each Michelson channel, then their worst
CHANNEL_ROWS = ("X", "Y", "Z", "worst")

#: columns of results/feasibility.csv
COLUMNS = ("mode", "modulation", "channels", "band", "band_hz", "duration", "channel", "limiting_channel",
           "bound_residual_ratio", "bound_residual_ratio_flat", "floor_ratio", "floor_ratio_flat",
           "days_to_requirement", "days_to_requirement_flat", "achieved_estimator", "achieved_residual_ratio",
           "achieved_residual_ratio_flat")


def product_days(ds: xr.Dataset, bound: str, channel: str, flat: bool = True) -> float:
    """Days of data at which ``bound`` of an estimate product meets the requirement (flat or
    per link x NSF) in ``channel``, from its stored spectra; inf where the sensing-noise floor
    alone reaches it (which is why the products store spectra, not days: a product holds no inf)."""
    sel = ds.sel(bound=bound, channel=channel)
    req = ds["requirement_flat_asd" if flat else "requirement_asd"].sel(channel=channel).values
    return crb.days_to_requirement(sel["bound_error_asd"].values ** 2, ds["bound_floor_asd"].sel(channel=channel).values ** 2,
                                   req, float(sel["bound_duration"]))


@dataclass(frozen=True)
class BoundRecord:
    """One bound an estimate product stores, in one channel (or the worst of X, Y, Z), read back as numbers."""

    bound: str                 # "band" or "fd"
    label: str                 # the product's band name for "band", else the bound's name
    channel: str               # X, Y, Z or "worst"
    limiting: str              # the channel whose number this is (the worst one for "worst")
    channels: str              # null channels of the fit
    band: tuple[float, float]
    duration: float
    ratio: float               # bound / (0.3 pm x NSF per link through the channel)
    ratio_flat: float          # bound / flat 0.3 pm
    floor_ratio: float
    floor_ratio_flat: float
    days: float                # to the per-link requirement (inf: never)
    days_flat: float           # to the flat requirement
    estimator: str             # of the achieved residual
    achieved_ratio: float
    achieved_ratio_flat: float


def _channel_record(ds: xr.Dataset, b: str, channel: str) -> BoundRecord:
    sel = ds.sel(bound=b)
    one = sel.sel(channel=channel)
    return BoundRecord(
        b, str(ds.attrs["band"]) if b == "band" else b, channel, channel, str(sel["bound_channels"].values),
        (float(sel["bound_band_low"]), float(sel["bound_band_high"])), float(sel["bound_duration"]),
        float(one["bound_residual_ratio"]), float(one["bound_residual_ratio_flat"]), float(one["floor_ratio"]),
        float(one["floor_ratio_flat"]), product_days(ds, b, channel, flat=False), product_days(ds, b, channel),
        str(sel["bound_estimator"].values), float(one["achieved_residual_ratio"]),
        float(one["achieved_residual_ratio_flat"]))


def _worst(records: list[BoundRecord]) -> BoundRecord:
    """The worst of a bound's channel records: each number the largest over X, Y, Z, the limiting
    channel the one of the largest flat bound."""
    top = max(records, key=lambda r: r.ratio_flat)
    return BoundRecord(top.bound, top.label, "worst", top.channel, top.channels, top.band, top.duration,
                       *(max(getattr(r, k) for r in records) for k in ("ratio", "ratio_flat", "floor_ratio",
                                                                      "floor_ratio_flat", "days", "days_flat")),
                       top.estimator, max(r.achieved_ratio for r in records),
                       max(r.achieved_ratio_flat for r in records))


def bound_records(ds: xr.Dataset, channels: tuple[str, ...] = CHANNEL_ROWS) -> list[BoundRecord]:
    """The bounds of an estimate product (none without fd), one record per bound and entry of
    ``channels`` (``"worst"``: the worst of X, Y, Z)."""
    if "bound" not in ds.coords:
        return []
    out = []
    for b in (str(v) for v in ds["bound"].values):
        per = {c: _channel_record(ds, b, c) for c in (str(v) for v in ds["channel"].values)}
        out += [_worst(list(per.values())) if c == "worst" else per[c] for c in channels]
    return out


def worst_records(ds: xr.Dataset) -> list[BoundRecord]:
    """Each bound's record for the worst of X, Y, Z: what a verdict over X, Y, Z is compared with."""
    return bound_records(ds, ("worst",))


def feasibility_rows(estimates: Mapping[Any, xr.Dataset]) -> list[dict[str, str]]:
    """One row per estimate product, bound and channel (X, Y, Z, worst); a whole-band bound shared
    by the band products of one channel family appears once. Keys need ``mode``,
    ``modulation``, ``channel`` attributes and ``bias`` (DWS-bias checks are left out)."""
    rows, seen = [], set()
    for key, ds in estimates.items():
        if getattr(key, "bias", False):
            continue
        for r in bound_records(ds):
            ident = (key.mode, key.modulation, key.channel, r.label, r.channel)
            if ident in seen:
                continue
            seen.add(ident)
            values = (r.ratio, r.ratio_flat, r.floor_ratio, r.floor_ratio_flat, r.days, r.days_flat)
            rows.append({"mode": key.mode, "modulation": key.modulation, "channels": r.channels, "band": r.label,
                         "band_hz": f"{r.band[0]:.6g}-{r.band[1]:.6g}", "duration": f"{r.duration:.6g}",
                         "channel": r.channel, "limiting_channel": r.limiting,
                         **{c: f"{v:.6g}" for c, v in zip(COLUMNS[8:14], values)},
                         "achieved_estimator": r.estimator, "achieved_residual_ratio": f"{r.achieved_ratio:.6g}",
                         "achieved_residual_ratio_flat": f"{r.achieved_ratio_flat:.6g}"})
    order = {c: k for k, c in enumerate(CHANNEL_ROWS)}
    rows.sort(key=lambda r: (r["mode"], r["modulation"], r["channels"], r["band"], order[r["channel"]]))
    return rows


def feasibility_csv(estimates: Mapping[Any, xr.Dataset]) -> str:
    """``results/feasibility.csv`` text (header only when no product carries a bound)."""
    lines = [",".join(COLUMNS)]
    lines += [",".join(row[c] for c in COLUMNS) for row in feasibility_rows(estimates)]
    return "\n".join(lines) + "\n"
