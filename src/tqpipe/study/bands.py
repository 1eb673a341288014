"""The per-band half of one estimation channel: every estimator's fit, the models in X, Y, Z, bounds and products.

:func:`tqpipe.study.channel.estimate_channel` builds the band-independent inputs once (the
rotations' design, fd's fit, the series in X, Y, Z) in a :class:`ChannelState`;
:func:`fit_band` fits each band and :func:`band_products` turns the fits into one estimate
product per band.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from .. import estimation, labels
from ..config import section_defaults
from .. import gaps
from ..estimation import eiv, selfcheck, subtract, wiener
from ..physics import phasemeter, quadratic
from ..spectra import tdi_asd, tdi_asd_averages
from ..tdi.delays import DelayModel
from . import feasibility, requirement, reuse
from .product import COMBINATIONS, MICHELSON, BandProduct, estimate_dataset

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ChannelSettings:
    """What the estimation section fixes for one channel, checked once."""

    bands: dict[str, tuple[float, float]]
    methods: list[str]
    primary: str
    combination: str
    model: str
    fd_eiv: bool
    order: int  # data and true TTL
    reg_order: int  # regressors: slow signals, a measured error bound
    filt: dict[str, Any]
    smooth: int
    dws_readouts: str = "primary"  # estimation.dws_readouts
    subtraction: str = "direct"  # estimation.subtraction

    @property
    def linear(self) -> list[str]:
        """The configured time-domain estimators (fitted per band and rotation)."""
        return [m for m in self.methods if estimation.REGISTRY[m].fit is not None]

    def needs(self, what: str) -> bool:
        """Whether a configured time-domain estimator takes input ``what`` (its table entry)."""
        return any(what in estimation.REGISTRY[m].inputs for m in self.linear)


@dataclass
class ChannelState:
    """What every step of one channel shares: its rotations, delays and filtered angle sets."""

    s: ChannelSettings
    catalogue: Mapping
    rotations: list[str]
    fd_extra: list[str]  # fd's joint families' rotations, after the channel's own
    fs: float
    t_all: np.ndarray
    ltt: Any
    delays: DelayModel
    angles: dict[str, tuple[np.ndarray, np.ndarray]]
    filtered: Any  # estimation.FilteredAngles
    dt: np.ndarray
    aa: phasemeter.PhasemeterFilter
    bias_shift: np.ndarray | None
    name: str = ""  # the channel family, e.g. C3_14
    dws_bias: float = 0.0  # rad, the readout bias of the DWS-bias check (as the caller gave it)
    #: the glitch self-check of the TDI series the estimate reads: (largest ratio, where)
    glitch: tuple[float, str] = (float("nan"), "")
    #: the TDI product's gap mask (its time axis), None without gaps
    valid: np.ndarray | None = None
    #: the ramped, normalised gap mask of the X, Y, Z series' ASDs and its slice of the orbit grid
    asd_weights: tuple[np.ndarray, slice] | None = None
    #: the job's values for its other null channels (:mod:`tqpipe.study.reuse`), None: kept by none
    shared: dict | None = None

    def once(self, key: tuple, make):
        """``make()``, or the value another null channel of the job computed under ``key``."""
        return reuse.once(self.shared, key, make)

    def shift_series(self, comb) -> tuple[np.ndarray, slice]:
        """ΔC·R_true through ``comb``: what the operating point's move adds to its data."""
        return estimation.channel_regressors(comb, self.filtered, ["true"], self.delays, self.s.reg_order,
                                             weights=self.bias_shift)


def dws_noise_to_signal(jitter: xr.Dataset, fs: float, band: tuple[float, float], order: int, edge: int
                        ) -> np.ndarray:
    """Band-limited variance of the DWS sensing noise over that of the true angle, (mosa, angle)."""
    out = np.empty((len(labels.MOSAS), 2))
    for a, angle in enumerate(("eta", "phi")):
        true = jitter[f"dws_{angle}"].sel(mosa=list(labels.MOSAS)).values
        meas = jitter[f"dws_{angle}_measured"].sel(mosa=list(labels.MOSAS)).values
        sig = estimation.bandpass(true, fs, band, order, pad=edge)[:, edge:-edge]
        err = estimation.bandpass(meas - true, fs, band, order, pad=edge)[:, edge:-edge]
        out[:, a] = err.var(axis=1) / sig.var(axis=1)
    return out


def rx_tx_correlation(cov: np.ndarray, model: str = "linear") -> np.ndarray:
    """Correlation of the RX and TX estimate of each (MOSA, angle, term) (and quadratic term),
    (24,) (quadratic model: 42) in ``parameter_names(model)`` order of the RX entries."""
    names = estimation.parameter_names(model)
    rx = [k for k, n in enumerate(names) if "_rx_" in n]
    tx = [names.index(names[k].replace("_rx_", "_tx_")) for k in rx]
    d = np.sqrt(np.diag(cov))
    return np.array([cov[i, j] / (d[i] * d[j]) for i, j in zip(rx, tx)])


def _fit_filter(ch: ChannelState, arrays: dict) -> dict[str, Any]:
    """The band-pass settings of a rotation's inputs: every input of the fit masked alike."""
    return {**ch.s.filt, "valid": arrays.get("valid")}


def noise_products(ch: ChannelState, design: list[dict], band: tuple[float, float]) -> list[dict]:
    """Per rotation, what the band's fit needs of the noise-only realisation's regressors: the
    Gram Σ_n of its band-passed sensing noise (the errors-in-variables prediction) and the noise
    Gram E[AᵀE] of ``corrected``. Computed for every band before the fits, so those regressors
    are not in memory while the fits run."""
    s, fs = ch.s, ch.fs
    out = []
    for arrays in design:
        filt = _fit_filter(ch, arrays)
        products = {}
        if "sim_noise" in arrays:  # band-passed once for the EIV Grams and the noise Gram
            sim_e = estimation.prepare(arrays["y"], arrays["sim_noise"], fs, band, **filt)[1]
            products["sigma_n"] = eiv.gram(sim_e)
            if "sim_measured" in arrays and s.needs("noise_gram"):
                sim_a = estimation.prepare(arrays["y"], arrays["sim_measured"], fs, band, **filt)[1]
                products["noise_gram"] = sim_a @ sim_e.T  # E[A^T E] from the independent noise-only realisation
                del sim_a
            del sim_e
        out.append(products)
    return out


def _prepared(ch: ChannelState, design: list[dict], band: tuple[float, float], noise: list[dict]
              ) -> tuple[list, list, list]:
    """Each rotation's band-passed, edge-cut inputs, its regressor noise-to-signal and its EIV Grams
    (``noise``: :func:`noise_products` of the band)."""
    s, fs = ch.s, ch.fs
    prepared, nsr_regressor, grams = [], [], []
    for arrays, products in zip(design, noise):
        filt = _fit_filter(ch, arrays)
        y, a = estimation.prepare(arrays["y"], arrays["measured"], fs, band, **filt)
        true = estimation.prepare(arrays["y"], arrays["true"], fs, band, **filt)[1]
        nsr_regressor.append(np.var(a - true, axis=1) / np.var(true, axis=1))
        # None: no noise-only product
        grams.append((eiv.gram(true), products["sigma_n"]) if "sigma_n" in products else None)
        del true
        p = {"y": y, "a": a, "noise": estimation.prepare(arrays["noise"], None, fs, band, **filt)[0]}
        if "valid" in arrays:
            p["weights"] = estimation.fit_weights(arrays["valid"], fs, band, n_parameters=a.shape[0], **s.filt)
        if "noise_gram" in products:
            p["noise_gram"] = products["noise_gram"]
        prepared.append(p)
    return prepared, nsr_regressor, grams


def _instruments(ch: ChannelState, arrays: dict, band: tuple[float, float]) -> np.ndarray | None:
    """The instruments of a rotation: the regressors of the redundant DWS readout, band-passed and
    cut like the data (None: no estimator takes them)."""
    if "redundant" not in arrays:
        return None
    return estimation.prepare(arrays["y"], arrays["redundant"], ch.fs, band, **_fit_filter(ch, arrays))[1]


def _linear_results(ch: ChannelState, design: list[dict], band: tuple[float, float], prepared: list[dict],
                    failed: dict[str, str]) -> dict[str, dict]:
    """Every time-domain estimator on every rotation, combined ivw and joint (failures recorded in ``failed``)."""
    s = ch.s
    ests: dict[str, list] = {m: [] for m in s.linear}
    for p, arrays in zip(prepared, design):
        shared: dict = {}  # this rotation's design SVD and basis spectra, once for all methods
        # band-passed when its fits run: one rotation's in memory at a time (their spectra stay)
        instruments = _instruments(ch, arrays, band)
        for method in s.linear:
            if method in failed:
                continue
            try:
                ests[method].append(estimation.linear_estimate(
                    p["y"], p["a"], method, noise_gram=p.get("noise_gram"), instruments=instruments,
                    weights=p.get("weights"), shared=shared))
            except ValueError as exc:  # e.g. the noise Gram as large as the signal: reported, not fatal
                if method == s.primary:
                    raise
                failed[method] = str(exc)
        del shared, instruments  # the SVD's (n, p) design: freed before the next rotation's
    results = {}
    for method in s.linear:
        if method in failed:
            continue
        covs = [e.covariance(s.smooth) for e in ests[method]]
        joint = estimation.combine_joint(ests[method], s.smooth)
        results[method] = {"ests": ests[method], "covs": covs,
                           "ivw": estimation.combine_ivw([e.estimate for e in ests[method]], covs),
                           "joint": joint[:2], "stacked": joint[2]}
    return results


def fit_band(ch: ChannelState, design: list[dict], band: tuple[float, float], fd_result: dict | None,
             fd_failed: dict[str, str], truth: np.ndarray, jitter: xr.Dataset, noise: list[dict]) -> tuple:
    """(band, results per estimator, diagnostics) of one fit band (``noise``: :func:`noise_products`)."""
    s, fs = ch.s, ch.fs
    prepared, nsr_regressor, grams = _prepared(ch, design, band, noise)
    failed = dict(fd_failed)
    results = _linear_results(ch, design, band, prepared, failed)
    if fd_result is not None:
        results["fd"] = fd_result
    results = {m: results[m] for m in s.methods if m in results}
    primary, smooth = s.primary, s.smooth
    # the Fisher matrices of a fit in the regressors' basis: the subtracting one's, or least squares'
    ls_like = (results[primary]["ests"] if estimation.REGISTRY[primary].regressor_basis else
               results["ls"]["ests"] if "ls" in results else
               [estimation.linear_estimate(p["y"], p["a"], "ls", weights=p.get("weights")) for p in prepared])
    fishers = [estimation.fisher_covariance(e, fs, band, smooth) for e in ls_like]
    edge = estimation.filter_edge(fs, band, s.filt["filter_order"], s.filt["edge_tolerance"])
    theta_primary = results[primary][s.combination][0]
    fit_residuals = [p["y"] - theta_primary @ p["a"] for p in prepared]
    # the signal-to-noise of each rotation's own fit (fd: the joint fit's band-passed residual)
    own = fit_residuals if estimation.REGISTRY[primary].fit is None else [e.residual for e in results[primary]["ests"]]
    diag = {
        "edge": edge,
        "chi2": max(selfcheck.chi2_dof(r, p["noise"], fs, band, smooth, data_rms=float(np.std(p["y"])))
                    for r, p in zip(fit_residuals, prepared)),
        "stationarity": max(selfcheck.stationarity(r) for r in fit_residuals),
        "nsr_regressor": np.array(nsr_regressor),
        "nsr_angle": ch.once(("nsr_angle", band, s.filt["filter_order"], edge), lambda: dws_noise_to_signal(
            jitter, fs, band, s.filt["filter_order"], int(np.ceil(edge * fs)))),
        "signal_to_noise": float(np.mean([np.std(p["y"] - r) / np.std(r) for p, r in zip(prepared, own)])),
        "fisher": estimation.combine_ivw([e.estimate for e in ls_like], fishers)[1],
        "failed": failed,
        "glitch": ch.glitch[0],
        "glitch_at": ch.glitch[1],
        "gaps": _gap_loss(prepared, results[primary]),
        # the second-order regressors' error 2ηe + e² depends on the signal: no noise-only Gram for it
        "eiv": (None, "the prediction is of the linear model") if s.model != "linear" else
               eiv.subtracting_prediction(grams, results, primary, s.combination, truth),
    }
    for m, r in results.items():  # keep what the product needs, free the spectra
        if m != "fd":  # fd's are kept small from the start
            r["ests"] = [(e.estimate, e.condition_number, e.n_samples) for e in r["ests"]]
    return band, results, diag


def _gap_loss(prepared: list[dict], primary: Mapping[str, Any]) -> tuple[float, float]:
    """(fraction of the fit window the gaps mask, σ factor √κ they cost) of the subtracting
    estimate: its band's mask for a time-domain one, fd's ramped mask for fd."""
    if "weights" not in prepared[0]:
        return 0.0, 1.0
    if "info" in primary:  # fd: its own mask and κ
        kappa = float(primary["info"]["variance_factor"])
        return 1.0 - 1.0 / kappa, float(np.sqrt(kappa))
    w = prepared[0]["weights"]
    return gaps.masked_fraction(w), float(np.sqrt(gaps.variance_factor(w)))


def gap_weighted(series: tuple[np.ndarray, slice], ch: ChannelState) -> tuple[np.ndarray, slice]:
    """A (values, slice) series of X, Y or Z times the ASD gap weights (unchanged without gaps)."""
    if ch.asd_weights is None:
        return series
    values, sl = series
    w, wsl = ch.asd_weights
    start, stop = max(sl.start, wsl.start), min(sl.stop, wsl.stop)
    return values[..., start - sl.start: stop - sl.start] * w[start - wsl.start: stop - wsl.start], slice(start, stop)


def _readout_difference_models(ch: ChannelState, fits: Mapping[str, tuple]) -> dict[str, tuple[np.ndarray, slice]]:
    """θ̂·R_D through X, Y, Z for the subtracting estimate of every band (bands, n): R_D the
    regressors of the primary minus the redundant readout, the Wiener subtraction's noise probe."""
    s = ch.s
    thetas = np.array([fits[b][1][s.primary][s.combination][0] for b in fits])
    out = {}
    for c in MICHELSON:
        regs, sl = estimation.channel_regressors(ch.catalogue[c], ch.filtered, ["readout_difference"], ch.delays,
                                                 s.reg_order, s.model)
        out[c] = gap_weighted((estimation.weighted_sum(thetas, regs[0]), sl), ch)
        del regs
    return out


def _wiener(ch: ChannelState, series: dict, est: dict, difference: dict, fixed: dict,
            asd_kw: Mapping[str, float]) -> dict[str, np.ndarray]:
    """The Wiener subtraction of one estimate (:mod:`tqpipe.estimation.wiener`): its gain h(f) and
    the residual and after-subtraction ASDs in X, Y, Z, (channel, frequency) each."""
    fs = ch.fs
    common = subtract.align({**series, **{f"est_{c}": v for c, v in est.items()},
                             **{f"diff_{c}": v for c, v in difference.items()}})[0]
    pad = int(round(fs / float(asd_kw["fmin"]))) if asd_kw.get("fmin") else common["est_X"].size
    out: dict[str, list] = {"gain": [], "residual": [], "after": []}
    for c in MICHELSON:
        f, model = tdi_asd(common[f"est_{c}"], fs, **asd_kw)
        if not np.array_equal(f, fixed["frequency"]):
            raise RuntimeError("the Wiener spectra are not on the product's frequency grid")
        gain = wiener.wiener_gain(model**2, tdi_asd(common[f"diff_{c}"], fs, **asd_kw)[1] ** 2, ch.s.dws_readouts)
        est_w = wiener.apply_gain(common[f"est_{c}"], fs, f, gain, pad)
        out["gain"].append(gain)
        out["residual"].append(tdi_asd(common[f"true_{c}"] - est_w, fs, **asd_kw)[1])
        out["after"].append(tdi_asd(common[f"before_{c}"] - est_w, fs, **asd_kw)[1])
    return {k: np.array(v) for k, v in out.items()}


def _xyz_models(ch: ChannelState, fits: Mapping[str, tuple]) -> tuple[list, dict, dict]:
    """The fitted models of every band, estimator and combination through X, Y, Z: θ·R with the
    channel's regressors R, built once (48 signals through the channel; a weighted pass costs 12
    per model) and kept for the cross-spectra of the bound and the residual's σ."""
    order_keys = [(b, m, c) for b, (_, results, _) in fits.items() for m in results for c in COMBINATIONS]
    thetas = np.array([fits[b][1][m][c][0] for b, m, c in order_keys])
    models, regressors_xyz = {}, {}
    for c in MICHELSON:
        regs, sl = estimation.channel_regressors(ch.catalogue[c], ch.filtered, ["measured"], ch.delays,
                                                 ch.s.reg_order, ch.s.model)
        regs = regs[0]
        models[c] = (estimation.weighted_sum(thetas, regs), sl)
        regressors_xyz[c] = (regs, sl)
        del regs
    return order_keys, models, regressors_xyz


def _residuals(ch: ChannelState, band_name: str, results: Mapping, order_keys: list, models: dict,
               series: dict, asd_kw: Mapping[str, float]) -> dict:
    """Per (estimator, combination): θ, its covariance, the residual ASDs in X, Y, Z and the aligned series."""
    summary = {}
    for method in results:
        for comb in COMBINATIONS:
            k = order_keys.index((band_name, method, comb))
            theta, cov = results[method][comb]
            est = {f"est_{c}": (models[c][0][k], models[c][1]) for c in MICHELSON}
            common = subtract.align({**series, **est})[0]
            resid = np.array([tdi_asd(common[f"true_{c}"] - common[f"est_{c}"], ch.fs, **asd_kw)[1]
                              for c in MICHELSON])
            summary[(method, comb)] = (theta, cov, resid, common)
    return summary


def _fixed_spectra(ch: ChannelState, common: dict, req_cfg: Mapping[str, Any], asd_kw: Mapping[str, float]) -> dict:
    """The band-independent ASDs: frequency grid, requirement curves, true TTL and the data before."""
    fs = ch.fs
    xyz = {c: ch.catalogue[c] for c in MICHELSON}
    f = tdi_asd(common["true_X"], fs, **asd_kw)[0]
    ttl_asd = np.array([tdi_asd(common[f"true_{c}"], fs, **asd_kw)[1] for c in MICHELSON])
    f_req, curves = requirement.curves_on_bins(xyz, ch.ltt, common["true_X"].shape[-1], fs, req_cfg, asd_kw)
    if not np.array_equal(f, f_req):
        raise AssertionError("requirement curves and residual ASDs on different bins")  # same grid by construction
    return {"frequency": f, "requirement": curves["per_link_nsf"], "requirement_flat": curves["flat"],
            "ttl": ttl_asd, "before": np.array([tdi_asd(common[f"before_{c}"], fs, **asd_kw)[1] for c in MICHELSON])}


def _bounds(ch: ChannelState, fixed: dict, regressors_xyz: dict, models: dict, series: dict, truth: np.ndarray,
            bound_info: dict | None, asd_kw: Mapping[str, float]) -> tuple[Any, dict]:
    """Floors and regressor cross-spectra in X, Y, Z on the residual's time range: the Cramér–Rao
    residual of fd's whole-band fit and of data limited to each fit band (fd's Fisher matrix on
    those bins), and what every estimate's σ propagates to the residual."""
    xyz = {c: ch.catalogue[c] for c in MICHELSON}
    covs, sensing, scales = {}, {}, None
    if bound_info is not None:
        covs = {**bound_info["sub_band_fisher"], "fd": bound_info["fisher"]}
        sensing, scales = bound_info["sensing_normal"], bound_info["sensing_scales"]
    spectra = feasibility.ChannelSpectra(
        feasibility.BoundInputs(xyz, regressors_xyz, ch.angles["measured"], ch.angles["true"], ch.dt, ch.delays,
                                ch.s.reg_order, ch.aa, truth),
        {**series, **{f"est_{c}": (models[c][0][0], models[c][1]) for c in MICHELSON}}, ch.fs, asd_kw,
        with_noise=bool(sensing), shared=ch.shared)
    return spectra, feasibility.bounds(spectra, covs, (fixed["requirement"], fixed["requirement_flat"]), sensing,
                                       scales)


def _product_bounds(ch: ChannelState, band_name: str, band: tuple[float, float], bounds: dict, summary: dict,
                    residual: np.ndarray, bound_info: dict | None) -> dict:
    """The bounds this band's product carries: of its own band, and of fd's whole band."""
    own = {}
    if band_name in bounds:
        own["band"] = feasibility.ProductBound(bounds[band_name], band, "+".join(ch.rotations), ch.s.primary,
                                               residual, bound_info["duration"])
    if "fd" in bounds:  # compared with fd's own residual, or the subtracting estimate's if fd failed
        fd_ach = ("fd", summary[("fd", "joint")][2]) if ("fd", "joint") in summary else (ch.s.primary, residual)
        own["fd"] = feasibility.ProductBound(bounds["fd"], bound_info["band"], "+".join(ch.rotations + ch.fd_extra),
                                             *fd_ach, bound_info["duration"])
    return own


def band_products(ch: ChannelState, fits: Mapping[str, tuple], series: dict, truth: np.ndarray,
                  bound_info: dict | None, cfg: Mapping[str, Any], measurements: xr.Dataset) -> dict[str, xr.Dataset]:
    """The estimate product of every band: subtraction in X, Y, Z, bounds, self-checks (the
    band-independent spectra in X, Y, Z taken from the job's other null channels, ``ch.shared``)."""
    s, fs = ch.s, ch.fs
    asd_kw = {"fmin": float(cfg["asd_band"][0]), "fmax": float(cfg["asd_band"][1])}
    # the requirement section travels with the estimation one (stages.run_estimate); the schema fills the rest
    req_cfg = {**section_defaults("requirement"), **dict(cfg.get("requirement") or {})}
    prior = float(measurements.attrs["ttl_magnitude"])
    order_keys, models, regressors_xyz = _xyz_models(ch, fits)
    models = {c: gap_weighted(v, ch) for c, v in models.items()}
    difference = _readout_difference_models(ch, fits) if s.subtraction == "wiener" else None
    out, fixed, spectra, bounds = {}, None, None, {}
    for band_name, (band, results, diag) in fits.items():
        summary = _residuals(ch, band_name, results, order_keys, models, series, asd_kw)
        theta, cov, residual, common = summary[(s.primary, s.combination)]
        if fixed is None:  # the same common range for every band: same channels, same delays
            window = {**series, **{f"est_{c}": models[c] for c in MICHELSON}}
            fixed = ch.once(("fixed_spectra", reuse.window_key(window), tuple(sorted(asd_kw.items())), repr(req_cfg)),
                            lambda: _fixed_spectra(ch, common, req_cfg, asd_kw))
            spectra, bounds = _bounds(ch, fixed, regressors_xyz, models, series, truth, bound_info, asd_kw)
        after = np.array([tdi_asd(common[f"before_{c}"] - common[f"est_{c}"], fs, **asd_kw)[1] for c in MICHELSON])
        diag["after"], diag["asd_averages"] = after, _asd_averages(common["before_X"].size, fs, asd_kw, fixed)
        diag["rx_tx"] = rx_tx_correlation(cov, s.model)
        diag["sigma_asd"] = lambda c, cov=cov, spectra=spectra: np.sqrt(spectra.error_psd(cov, c))  # at the peaks only
        diag["checks"] = _self_checks(diag, fixed, residual, cov, results[s.primary], prior, cfg["self_checks"],
                                      s.model)
        if difference is not None:
            k = list(fits).index(band_name)
            diag["wiener"] = _wiener(ch, series, {c: (models[c][0][order_keys.index((band_name, s.primary, s.combination))],
                                                     models[c][1]) for c in MICHELSON},
                                     {c: (v[k], sl) for c, (v, sl) in difference.items()}, fixed, asd_kw)
        own = _product_bounds(ch, band_name, band, bounds, summary, residual, bound_info)
        out[band_name] = estimate_dataset(BandProduct(ch.name, band_name, band, ch.rotations, results, summary,
                                                      s.primary, s.combination, theta, cov, truth, fixed, residual,
                                                      after, diag, ch.dws_bias, own, s.model,
                                                      requirement.check_convention(req_cfg["convention"]),
                                                      quadratic.magnitude_of(measurements)))
    del regressors_xyz, spectra  # the spectra's regressors, held to the last band
    return out


def _self_checks(diag: Mapping[str, Any], fixed: Mapping[str, np.ndarray], residual: np.ndarray, cov: np.ndarray,
                 primary: Mapping[str, Any], prior: float, bounds: Mapping[str, float],
                 model: str = "linear") -> dict[str, Any]:
    """The :mod:`tqpipe.selfcheck` values of the subtracting estimate and their verdict."""
    const = np.array([n.endswith("constant") for n in estimation.parameter_names(model)])
    raises = selfcheck.subtraction_raises(fixed["before"], diag["after"], diag["asd_averages"][1],
                                          float(bounds["subtraction_harm_sigma"]))
    values = {
        "chi2": diag["chi2"],
        "stationarity": diag["stationarity"],
        "subtraction_gain": selfcheck.subtraction_gain(fixed["frequency"], fixed["ttl"], residual),
        "subtraction_harm": selfcheck.subtraction_harm(raises, diag["asd_averages"][2]),
        "sigma_prior": float(np.sqrt(np.diag(cov))[const].max() / prior) if prior > 0 else float("inf"),
        "condition": float(max(e[1] for e in primary["ests"])),
        "glitch": float(diag["glitch"]),
    }
    ok, failed = selfcheck.verdict(values, bounds)
    return {"values": values, "ok": ok, "failed": failed, "raises": raises}


def _asd_averages(n: int, fs: float, asd_kw: Mapping[str, float], fixed: Mapping[str, np.ndarray]
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`tdi_asd_averages` of the product's ASDs (``n`` samples), checked to be on their grid."""
    out = tdi_asd_averages(n, fs, **asd_kw)
    if not np.array_equal(out[0], fixed["frequency"]):
        raise RuntimeError("the ASD averages are not on the product's frequency grid")
    return out
