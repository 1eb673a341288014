"""One estimation channel end to end: regressors, fits per rotation, combination, subtraction.

``estimate_channel`` takes the products of the earlier stages as Datasets
(:class:`ChannelInputs`) and returns the estimate products of one channel, one per band
(``results/estimates/{mode}_{modulation}_{channel}_{band}.nc``); ``estimate_variant`` is the
single-band form.
The numerics live in :mod:`tqpipe.estimate` and :mod:`tqpipe.subtract`.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from .. import estimation, labels
from . import feasibility, requirement
from ..physics import phasemeter, quadratic
from ..config import section_defaults
from ..estimation import eiv, selfcheck, subtract
from ..physics.orbits import tdi_delays
from .product import COMBINATIONS, MICHELSON, BandProduct, estimate_dataset
from ..spectra import tdi_asd, tdi_asd_averages
from ..tdi.delays import DelayModel

log = logging.getLogger(__name__)



def channel_rotations(channel: str, catalogue: Mapping) -> list[str]:
    """Catalogue entries of a channel family: ``C3_14`` -> ``C3_14_r1..r3``; a plain entry
    (e.g. a path-string combination) is its own single member."""
    rot = [f"{channel}_r{k}" for k in (1, 2, 3)]
    if all(r in catalogue for r in rot):
        return rot
    if channel in catalogue:
        return [channel]
    raise ValueError(f"channel {channel!r}: neither it nor {rot} is in the TDI catalogue")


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


def phasemeter_filter(measurements: xr.Dataset) -> phasemeter.PhasemeterFilter:
    """The anti-aliasing filter the measurements went through (the DWS readout shares it)."""
    if "phasemeter_filter_taps" not in measurements:
        raise ValueError("measurements file lacks 'phasemeter_filter_taps' (made by an older tqpipe? rerun the "
                         "measurements stage)")
    return phasemeter.from_taps(measurements["phasemeter_filter_taps"].values,
                                int(measurements.attrs["laser_oversample"]),
                                float(measurements.attrs["sampling_rate"]))


@dataclass(frozen=True)
class ChannelInputs:
    """The products of the earlier stages that one estimate reads."""

    orbits: xr.Dataset
    jitter: xr.Dataset
    measurements: xr.Dataset
    tdi: xr.Dataset
    #: the noise-only jitter product of the same mode (``results/jitter/{mode}_noise_only.nc``,
    #: :func:`tqpipe.physics.closedloop.noise_only_jitter`): the ``corrected`` estimator, fd's EIV term
    #: and the errors-in-variables prediction (:func:`tqpipe.estimation.eiv.subtracting_prediction`)
    #: read it; None (an imported lisainstrument file) leaves the prediction NaN with the reason
    noise_only: xr.Dataset | None = None


def estimate_variant(inputs: ChannelInputs, catalogue: Mapping, channel: str, band_name: str,
                     cfg: Mapping[str, Any], tdi_cfg: Mapping[str, Any], seed: int,
                     dws_bias: float = 0.0) -> xr.Dataset:
    """Estimate the 48 TTL parameters from ``channel`` in ``band_name`` and subtract in X, Y, Z."""
    return estimate_channel(inputs, catalogue, channel, [band_name], cfg, tdi_cfg, seed, dws_bias)[band_name]


def _noise_only_angles(inputs: ChannelInputs) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Measured angles and sensing noise of the noise-only realisation (for ``corrected``)."""
    sim, jitter = inputs.noise_only, inputs.jitter
    if sim is None:
        raise ValueError("estimator 'corrected' needs the noise-only jitter product "
                         "(results/jitter/{mode}_noise_only.nc)")
    if sim.attrs.get("mode") != jitter.attrs.get("mode") or sim.sizes["time"] != jitter.sizes["time"]:
        raise ValueError(f"noise-only jitter ({sim.attrs.get('mode')} mode, {sim.sizes['time']} samples) does not "
                         f"belong to the jitter ({jitter.attrs.get('mode')} mode, {jitter.sizes['time']} samples)")
    sim_m, sim_t = _angles(sim, "_measured"), _angles(sim, "")
    return {"sim_measured": sim_m, "sim_noise": (sim_m[0] - sim_t[0], sim_m[1] - sim_t[1])}


def _angles(jitter: xr.Dataset, kind: str, bias: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(eta, phi) (6, n) of ``dws_{angle}{kind}`` in MOSA order, checked finite."""
    out = []
    for angle in ("eta", "phi"):
        name = f"dws_{angle}{kind}"
        if name not in jitter:
            raise ValueError(f"jitter file lacks variable {name!r} (needed by the configured estimators)")
        arr = jitter[name].sel(mosa=list(labels.MOSAS)).values + bias
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"jitter variable {name!r} contains NaN or inf; no fit attempted")
        out.append(arr)
    return out[0], out[1]


def _fd_extra_rotations(cfg: Mapping[str, Any], channel: str, catalogue: Mapping) -> list[str]:
    """Rotations of ``estimation.fd.joint_channels`` fitted jointly with the channel's own (own ones dropped)."""
    own = channel_rotations(channel, catalogue)
    extra = [r for fam in cfg["fd"]["joint_channels"] for r in channel_rotations(fam, catalogue)]
    return [r for k, r in enumerate(extra) if r not in own and r not in extra[:k]]


def _fd_results(design: list[dict], fs: float, cfg: Mapping[str, Any], n_own: int, eiv: bool,
                sub_bands: Mapping[str, tuple[float, float]], fd_band: tuple[float, float]) -> dict:
    """The fd estimate over all rotations in ``design`` (the channel's own ``n_own`` first), in
    the layout of the linear estimators' results (per-rotation fits: each own rotation alone)."""
    fd_cfg = cfg["fd"]
    window = fd_cfg["window"]
    options = estimation.FdOptions(fd_band,
                                   int(fd_cfg["iterations"]), int(cfg["smooth_bins"]),
                                   window[0] if len(window) == 1 else tuple(window),
                                   sub_bands=tuple(sub_bands.values()))
    noise = ([d["sim_measured"] for d in design], [d["sim_noise"] for d in design]) if eiv else None
    est = estimation.fd_estimate([d["y"] for d in design], [d["measured"] for d in design], fs, options,
                                 regressor_noise=noise, each_channel=True)
    own = est.channels[:n_own]
    combined = (est.estimate, est.covariance)
    info = {"fisher": est.fisher_covariance, "band": est.band, "n_bins": est.n_bins, "iterations": est.iterations,
            "eiv_corrected": est.eiv_corrected, "condition": est.condition_number, "n_channels": len(design),
            "window": " ".join(str(w) for w in window), "duration": est.n_samples / fs,
            "sub_band_fisher": dict(zip(sub_bands, est.sub_band_fisher))}
    return {"ests": [(e.estimate, e.condition_number, e.n_samples) for e in own],
            "covs": [e.covariance for e in own], "ivw": combined, "joint": combined, "info": info}


def rx_tx_correlation(cov: np.ndarray, model: str = "linear") -> np.ndarray:
    """Correlation of the RX and TX estimate of each (MOSA, angle, term) (and quadratic term),
    (24,) (quadratic model: 42) in ``parameter_names(model)`` order of the RX entries."""
    names = estimation.parameter_names(model)
    rx = [k for k, n in enumerate(names) if "_rx_" in n]
    tx = [names.index(names[k].replace("_rx_", "_tx_")) for k in rx]
    d = np.sqrt(np.diag(cov))
    return np.array([cov[i, j] / (d[i] * d[j]) for i, j in zip(rx, tx)])


def _truth(measurements: xr.Dataset, model: str) -> np.ndarray:
    """The true parameters in ``parameter_names(model)`` order: the 48 linear coefficients, for
    ``quadratic`` followed by ``ttl_quadratic_coefficients`` (zero when the file has none:
    the simulation's second-order TTL was off)."""
    mosas = list(labels.MOSAS)
    truth = measurements["ttl_coefficients"].sel(mosa=mosas).values.reshape(-1)
    if model == "linear":
        return truth
    quad = quadratic.coefficients_of(measurements)
    if quad is None:
        quad = np.zeros((len(mosas), 2, 3))
    return np.concatenate([truth, quad.reshape(-1)])


def estimate_channel(inputs: ChannelInputs, catalogue: Mapping, channel: str, bands: Sequence[str],
                     cfg: Mapping[str, Any], tdi_cfg: Mapping[str, Any], seed: int,
                     dws_bias: float = 0.0) -> dict[str, xr.Dataset]:
    """One estimate product per band in ``bands`` from the same channel.

    Everything that does not depend on the band is computed once: the regressors of the
    channel's rotations, the true TTL, the channel before subtraction and the requirement
    curve (and their ASDs). The estimated TTL in X, Y, Z is the fitted model pushed through
    each channel in one pass (:func:`estimation.build_regressors` with ``weights``).

    Every linear estimator of ``cfg["estimators"]`` (:data:`estimation.METHODS`) is combined
    over the rotations both ways (``ivw``: the paper's inverse-variance mean; ``joint``: GLS
    with the shared noise). ``fd`` (:func:`estimation.fd_estimate`) is fitted once, jointly
    over the raw rotations (and those of ``cfg["fd"]["joint_channels"]``) in
    ``cfg["fd"]["band"]``, and stored in every band's product under both combination labels
    (its joint fit is the combination). ``cfg["subtract_with"]`` (None: ``cfg["estimators"][0]``)
    with ``cfg["combination"]`` is the estimate used for the subtraction and the headline
    numbers. ``corrected`` and fd's EIV term take the noise-only simulation from
    ``inputs.noise_only``.
    """
    orbits, jitter, measurements, tdi = inputs.orbits, inputs.jitter, inputs.measurements, inputs.tdi
    fs = float(orbits.attrs["sampling_rate"])
    checked = {b: estimation.check_band(cfg["bands"][b], fs, name=f"estimation.bands.{b}") for b in bands}
    methods = list(cfg.get("estimators", ["ls"]))
    unknown = [m for m in methods if m not in estimation.ESTIMATORS]
    if unknown or not methods:
        raise ValueError(f"estimation.estimators: {unknown or methods} not among {estimation.ESTIMATORS}")
    primary, combination = cfg.get("subtract_with") or methods[0], cfg.get("combination", "ivw")
    if primary not in methods:
        raise ValueError(f"estimation.subtract_with: {primary!r} is not among estimation.estimators {methods}")
    linear = [m for m in methods if m != "fd"]
    model = estimation.check_model(cfg.get("model", "linear"))
    if model != "linear" and any(m not in estimation.QUADRATIC_ESTIMATORS for m in methods):
        raise ValueError(f"estimation.model {model!r} supports estimation.estimators "
                         f"{list(estimation.QUADRATIC_ESTIMATORS)} only, got {methods}")
    fd_eiv = "fd" in methods and bool(cfg["fd"]["eiv_correction"])
    fd_extra = _fd_extra_rotations(cfg, channel, catalogue) if "fd" in methods else []
    if combination not in COMBINATIONS:
        raise ValueError(f"estimation.combination must be one of {COMBINATIONS}, got {combination!r}")
    order = int(tdi_cfg["order"])  # data and true TTL
    reg_order = int(cfg["regressor_order"])  # regressors: slow signals, a measured error bound
    filt = {"edge_tolerance": float(cfg["edge_tolerance"]), "filter_order": int(cfg["filter_order"])}
    smooth = int(cfg["smooth_bins"])
    t_all = orbits["time"].values
    ltt = tdi_delays(orbits, t_all, tdi_cfg["use_ranging_bias"])
    delays = DelayModel(ltt, fs, delay_order=int(tdi_cfg["delay_order"]))
    mosas = list(labels.MOSAS)
    # a readout bias leaves the readouts as they were: the loop moves the true angle instead
    angles = {"measured": _angles(jitter, "_measured"), "true": _angles(jitter, "")}
    if "iv" in methods:
        angles["redundant"] = _angles(jitter, "_redundant")
    if "corrected" in methods or fd_eiv:
        angles.update(_noise_only_angles(inputs))
    elif inputs.noise_only is not None:  # the errors-in-variables prediction: the sensing noise alone
        angles["sim_noise"] = _noise_only_angles(inputs)["sim_noise"]
    # regressor sets that feed diagnostics only: float32 is plenty
    diagnostic = {"true"} | ({"sim_noise"} if "sim_measured" not in angles else set())
    log.info("estimate %s: bands %s, estimators %s", channel, list(bands), methods)
    dt = t_all - float(measurements.attrs["ttl_drift_epoch"])
    truth = _truth(measurements, model)
    bias_shift = quadratic.operating_point_shift(measurements, float(dws_bias))
    if bias_shift is not None:  # the coupling the data now carry
        truth = truth + np.concatenate([bias_shift, np.zeros(truth.size - bias_shift.size)])
        log.info("DWS bias %g rad: linear constants shift by up to %.3g m/rad", dws_bias, np.abs(bias_shift).max())

    def shift_series(comb) -> tuple[np.ndarray, slice]:
        """ΔC·R_true through ``comb``: what the operating point's move adds to its data."""
        return estimation.channel_regressors(comb, filtered, ["true"], delays, reg_order, weights=bias_shift)
    prior = float(measurements.attrs["ttl_magnitude"])
    aa = phasemeter_filter(measurements)

    # data: clock-corrected null-channel rotations on the TDI time grid, with their regressors,
    # on one window common to all rotations (the joint combination pairs their samples)
    t_tdi = tdi["time"].values
    offset = int(np.searchsorted(t_all, t_tdi[0]))
    rotations = channel_rotations(channel, catalogue)
    missing = [r for r in rotations + fd_extra if r not in tdi["channel"].values]
    if missing:
        raise ValueError(f"TDI file lacks channels {missing}; add them to tdi.channels")
    kinds = list(angles)
    # every angle set passes the phasemeter filter once, for all rotations and X, Y, Z
    filtered = estimation.FilteredAngles(angles, dt, aa)
    built = {}
    fd_kinds = [k for k in kinds if k == "measured" or (fd_eiv and k in ("sim_measured", "sim_noise"))]
    for rot in rotations + fd_extra:  # every angle set of a rotation in one pass (shared interpolation weights)
        use = kinds if rot in rotations else fd_kinds  # the other families: fd's sets only
        regs, sl = estimation.channel_regressors(catalogue[rot], filtered, use, delays, reg_order, model)
        built[rot] = {k: ((regs[j].astype(np.float32) if k in diagnostic else regs[j].copy()), sl)
                      for j, k in enumerate(use)}
        del regs
    filtered.release([k for k in kinds if k not in ("measured", "true")])
    # the noise the null channel carries: the channel minus its true TTL (the self-checks' model)
    m_off = int(np.searchsorted(t_all, measurements["time"].values[0]))
    meas_delays = delays.sliced(slice(m_off, m_off + measurements.sizes["time"]))
    ttl_eta = measurements["ttl_true"].sel(mosa=mosas).values
    ttl_null = subtract.tdi_of_eta({r: catalogue[r] for r in rotations}, ttl_eta, meas_delays, fs, order)
    lo = max(offset, *(r["measured"][1].start for r in built.values()),
             *(sl.start + m_off for _, sl in ttl_null.values()))
    hi = min(offset + t_tdi.size, *(r["measured"][1].stop for r in built.values()),
             *(sl.stop + m_off for _, sl in ttl_null.values()))
    design = []
    for rot in rotations + fd_extra:
        arrays = {k: reg[:, lo - sl.start: hi - sl.start] for k, (reg, sl) in built[rot].items()}
        arrays["y"] = tdi["tdi"].sel(channel=rot).values[lo - offset: hi - offset]
        if rot in ttl_null:
            vals, sl = ttl_null[rot]
            arrays["noise"] = arrays["y"] - vals[lo - m_off - sl.start: hi - m_off - sl.start]
        if bias_shift is not None:  # after the noise: the shift is TTL, not noise
            values, sl = shift_series(catalogue[rot])
            if sl.start > lo or sl.stop < hi:
                raise AssertionError("the bias shift does not cover the fit window")  # same chains, same delays
            arrays["y"] = arrays["y"] + values[0, lo - sl.start: hi - sl.start]
        design.append(arrays)
    del built, ttl_null
    # fd: band-independent, once over the raw rotations (its transforms freed before the bands)
    fd_result, fd_failed, bound_info = None, {}, None
    if "fd" in methods:
        # fd's Fisher matrix restricted to each fit band: the Cramér–Rao bound of band-limited data
        fd_lo, fd_hi = estimation.fit_band(cfg["fd"]["band"], float(cfg["fd"]["min_cycles"]), t_all.size / fs, fs)
        inside = {b: band for b, band in checked.items() if fd_lo <= band[0] and band[1] <= fd_hi}
        try:
            fd_result = _fd_results(design, fs, cfg, len(rotations), fd_eiv, inside, (fd_lo, fd_hi))
            bound_info = fd_result["info"]
        except ValueError as exc:  # e.g. N - G not positive definite: reported, not fatal unless it subtracts
            if primary == "fd" or not fd_eiv:
                raise
            fd_failed["fd"] = str(exc)
            # the bound needs no errors-in-variables correction: its Fisher matrix from plain fd
            bound_info = _fd_results(design, fs, cfg, len(rotations), False, inside, (fd_lo, fd_hi))["info"]
    design = design[:len(rotations)]

    # band-independent subtraction products: true TTL (from ttl_true), data before, requirement
    xyz = {ch: catalogue[ch] for ch in MICHELSON}
    true_ttl = subtract.tdi_of_eta(xyz, ttl_eta, meas_delays, fs, order)
    series = {f"true_{c}": (v, slice(s.start + m_off, s.stop + m_off)) for c, (v, s) in true_ttl.items()}
    series |= {f"before_{c}": (tdi["tdi"].sel(channel=c).values, slice(offset, offset + t_tdi.size)) for c in MICHELSON}
    if bias_shift is not None:  # the true TTL and the data in X, Y, Z move alike
        for c in MICHELSON:
            values, sl = shift_series(xyz[c])
            for kind in ("true", "before"):
                series[f"{kind}_{c}"] = subtract.add_aligned(series[f"{kind}_{c}"], (values[0], sl))
    asd_kw = {"fmin": float(cfg["asd_band"][0]), "fmax": float(cfg["asd_band"][1])}
    # the requirement section travels with the estimation one (stages.run_estimate); the schema fills the rest
    req_cfg = {**section_defaults("requirement"), **dict(cfg.get("requirement") or {})}
    eta_m, phi_m = angles["measured"]

    fits = {}
    for band_name, band in checked.items():
        prepared, nsr_regressor, grams = [], [], []
        for arrays in design:
            y, a = estimation.prepare(arrays["y"], arrays["measured"], fs, band, **filt)
            true = estimation.prepare(arrays["y"], arrays["true"], fs, band, **filt)[1]
            nsr_regressor.append(np.var(a - true, axis=1) / np.var(true, axis=1))
            grams.append(eiv.rotation_grams(arrays, true, fs, band, filt))
            del true
            p = {"y": y, "a": a, "noise": estimation.prepare(arrays["noise"], None, fs, band, **filt)[0]}
            if "redundant" in arrays:
                p["z"] = estimation.prepare(arrays["y"], arrays["redundant"], fs, band, **filt)[1]
            if "sim_measured" in arrays and "corrected" in methods:
                sim_a = estimation.prepare(arrays["y"], arrays["sim_measured"], fs, band, **filt)[1]
                sim_e = estimation.prepare(arrays["y"], arrays["sim_noise"], fs, band, **filt)[1]
                p["gram"] = sim_a @ sim_e.T  # E[A^T E] from the independent noise-only realisation
                del sim_a, sim_e
            prepared.append(p)
        results, failed = {}, dict(fd_failed)
        for method in linear:
            try:
                ests = [estimation.linear_estimate(p["y"], p["a"], method, noise_gram=p.get("gram"),
                                                 instruments=p.get("z")) for p in prepared]
            except ValueError as exc:  # e.g. the noise Gram as large as the signal: reported, not fatal
                if method == primary:
                    raise
                failed[method] = str(exc)
                continue
            covs = [e.covariance(smooth) for e in ests]
            joint = estimation.combine_joint(ests, smooth)
            results[method] = {"ests": ests, "covs": covs,
                               "ivw": estimation.combine_ivw([e.estimate for e in ests], covs),
                               "joint": joint[:2], "stacked": joint[2]}
        if fd_result is not None:
            results["fd"] = fd_result
        results = {m: results[m] for m in methods if m in results}
        ls_like = results[primary]["ests"] if primary not in ("iv", "fd") else \
            [estimation.linear_estimate(p["y"], p["a"], "ls") for p in prepared]
        fishers = [estimation.fisher_covariance(e, fs, band, smooth) for e in ls_like]
        edge = estimation.filter_edge(fs, band, int(cfg["filter_order"]), float(cfg["edge_tolerance"]))
        theta_primary = results[primary][combination][0]
        fit_residuals = [p["y"] - theta_primary @ p["a"] for p in prepared]
        # the signal-to-noise of each rotation's own fit (fd: the joint fit's band-passed residual)
        own = fit_residuals if primary == "fd" else [e.residual for e in results[primary]["ests"]]
        diag = {
            "edge": edge,
            "chi2": max(selfcheck.chi2_dof(r, p["noise"], fs, band, smooth, data_rms=float(np.std(p["y"])))
                        for r, p in zip(fit_residuals, prepared)),
            "stationarity": max(selfcheck.stationarity(r) for r in fit_residuals),
            "nsr_regressor": np.array(nsr_regressor),
            "nsr_angle": dws_noise_to_signal(jitter, fs, band, int(cfg["filter_order"]), int(np.ceil(edge * fs))),
            "signal_to_noise": float(np.mean([np.std(p["y"] - r) / np.std(r) for p, r in zip(prepared, own)])),
            "fisher": estimation.combine_ivw([e.estimate for e in ls_like], fishers)[1],
            "failed": failed,
            # the second-order regressors' error 2ηe + e² depends on the signal: no noise-only Gram for it
            "eiv": (None, "the prediction is of the linear model") if model != "linear" else
                   eiv.subtracting_prediction(grams, results, primary, combination, truth),
        }
        for m, r in results.items():  # keep what the product needs, free the spectra
            if m != "fd":  # fd's are kept small from the start
                r["ests"] = [(e.estimate, e.condition_number, e.n_samples) for e in r["ests"]]
        fits[band_name] = (band, results, diag)
        del prepared, ls_like, own

    # the fitted models of every band, estimator and combination through X, Y, Z: θ·R with the
    # channel's 48 regressors R, built once (48 signals through the channel; a weighted pass
    # costs 12 per model) and kept for the cross-spectra of the bound and the residual's σ
    order_keys = [(b, m, c) for b, (_, results, _) in fits.items() for m in results for c in COMBINATIONS]
    thetas = np.array([fits[b][1][m][c][0] for b, m, c in order_keys])
    models, regressors_xyz = {}, {}
    for ch in MICHELSON:
        regs, sl = estimation.channel_regressors(xyz[ch], filtered, ["measured"], delays, reg_order, model)
        regs = regs[0]
        models[ch] = (estimation.weighted_sum(thetas, regs), sl)
        regressors_xyz[ch] = (regs, sl)
        del regs

    out = {}
    fixed = None
    for band_name, (band, results, diag) in fits.items():
        summary = {}
        for method in results:
            for comb in COMBINATIONS:
                k = order_keys.index((band_name, method, comb))
                theta, cov = results[method][comb]
                est = {f"est_{c}": (models[c][0][k], models[c][1]) for c in MICHELSON}
                common = subtract.align({**series, **est})[0]
                resid = np.array([tdi_asd(common[f"true_{c}"] - common[f"est_{c}"], fs, **asd_kw)[1]
                                  for c in MICHELSON])
                summary[(method, comb)] = (theta, cov, resid, common)
        theta, cov, residual, common = summary[(primary, combination)]
        if fixed is None:  # the same common range for every band: same channels, same delays
            f = tdi_asd(common["true_X"], fs, **asd_kw)[0]
            ttl_asd = np.array([tdi_asd(common[f"true_{c}"], fs, **asd_kw)[1] for c in MICHELSON])
            f_req, curves = requirement.curves_on_bins(xyz, ltt, common["true_X"].shape[-1], fs, req_cfg,
                                                       asd_kw)
            if not np.array_equal(f, f_req):
                raise AssertionError("requirement curves and residual ASDs on different bins")  # same grid by construction
            fixed = {"frequency": f, "requirement": curves["per_link_nsf"], "requirement_flat": curves["flat"],
                     "ttl": ttl_asd,
                     "before": np.array([tdi_asd(common[f"before_{c}"], fs, **asd_kw)[1] for c in MICHELSON])}
            # floors and regressor cross-spectra in X, Y, Z on the residual's time range: the
            # Cramér–Rao residual of fd's whole-band fit and of data limited to each fit band (fd's
            # Fisher matrix on those bins), and every estimate's σ propagated to the residual
            spectra = feasibility.ChannelSpectra(
                feasibility.BoundInputs(xyz, regressors_xyz, angles["measured"], angles["true"], dt, delays, reg_order,
                                        aa, truth),
                {**series, **{f"est_{c}": (models[c][0][0], models[c][1]) for c in MICHELSON}}, fs, asd_kw)
            covs = {}
            if bound_info is not None:
                covs = {**bound_info["sub_band_fisher"], "fd": bound_info["fisher"]}
            bounds = feasibility.bounds(spectra, covs, (fixed["requirement"], fixed["requirement_flat"]))
        after = np.array([tdi_asd(common[f"before_{c}"] - common[f"est_{c}"], fs, **asd_kw)[1] for c in MICHELSON])
        diag["after"], diag["asd_averages"] = after, _asd_averages(common["before_X"].size, fs, asd_kw, fixed)
        diag["rx_tx"] = rx_tx_correlation(cov, model)
        diag["sigma_asd"] = lambda ch, cov=cov: np.sqrt(spectra.error_psd(cov, ch))  # at the peaks only
        diag["checks"] = _self_checks(diag, fixed, residual, cov, results[primary], prior, cfg["self_checks"], model)
        own = {}
        if band_name in bounds:
            own["band"] = feasibility.ProductBound(bounds[band_name], band, "+".join(rotations), primary, residual,
                                                   bound_info["duration"])
        if "fd" in bounds:  # compared with fd's own residual, or the subtracting estimate's if fd failed
            fd_ach = ("fd", summary[("fd", "joint")][2]) if ("fd", "joint") in summary else (primary, residual)
            own["fd"] = feasibility.ProductBound(bounds["fd"], bound_info["band"], "+".join(rotations + fd_extra),
                                                 *fd_ach, bound_info["duration"])
        out[band_name] = estimate_dataset(BandProduct(channel, band_name, band, rotations, results, summary,
                                                        primary, combination, theta, cov, truth, fixed, residual,
                                                        after, diag, dws_bias, own, model,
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

