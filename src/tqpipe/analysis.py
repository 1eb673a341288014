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

from . import estimation, labels, noise, phasemeter
from .estimation import selfcheck, subtract
from .io import cf_attrs
from .orbits import tdi_delays
from .spectra import tdi_asd
from .tdi.delays import DelayModel

log = logging.getLogger(__name__)

MICHELSON = ("X", "Y", "Z")
#: combinations of the rotation estimates: the paper's inverse-variance mean, the joint GLS
COMBINATIONS = ("ivw", "joint")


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
    #: :func:`tqpipe.closedloop.noise_only_jitter`); only the ``corrected`` estimator reads it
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


def rx_tx_correlation(cov: np.ndarray) -> np.ndarray:
    """Correlation of the RX and TX estimate of each (MOSA, angle, term), (24,) in
    ``parameter_names`` order of the RX entries."""
    names = estimation.parameter_names()
    rx = [k for k, n in enumerate(names) if "_rx_" in n]
    tx = [names.index(names[k].replace("_rx_", "_tx_")) for k in rx]
    d = np.sqrt(np.diag(cov))
    return np.array([cov[i, j] / (d[i] * d[j]) for i, j in zip(rx, tx)])


def estimate_channel(inputs: ChannelInputs, catalogue: Mapping, channel: str, bands: Sequence[str],
                     cfg: Mapping[str, Any], tdi_cfg: Mapping[str, Any], seed: int,
                     dws_bias: float = 0.0) -> dict[str, xr.Dataset]:
    """One estimate product per band in ``bands`` from the same channel.

    Everything that does not depend on the band is computed once: the regressors of the
    channel's rotations, the true TTL, the channel before subtraction and the requirement
    curve (and their ASDs). The estimated TTL in X, Y, Z is the fitted model pushed through
    each channel in one pass (:func:`estimation.build_regressors` with ``weights``).

    Every estimator of ``cfg["estimators"]`` (:data:`estimation.METHODS`) is combined over the
    rotations both ways (``ivw``: the paper's inverse-variance mean; ``joint``: GLS with the
    shared noise); ``cfg["estimators"][0]`` with ``cfg["combination"]`` is the estimate
    used for the subtraction and the headline numbers. ``corrected`` takes its noise Gram
    from ``inputs.noise_only``.
    """
    orbits, jitter, measurements, tdi = inputs.orbits, inputs.jitter, inputs.measurements, inputs.tdi
    fs = float(orbits.attrs["sampling_rate"])
    checked = {b: estimation.check_band(cfg["bands"][b], fs, name=f"estimation.bands.{b}") for b in bands}
    methods = list(cfg.get("estimators", ["ls"]))
    unknown = [m for m in methods if m not in estimation.METHODS]
    if unknown or not methods:
        raise ValueError(f"estimation.estimators: {unknown or methods} not among {estimation.METHODS}")
    primary, combination = methods[0], cfg.get("combination", "ivw")
    if combination not in COMBINATIONS:
        raise ValueError(f"estimation.combination must be one of {COMBINATIONS}, got {combination!r}")
    order = int(tdi_cfg["order"])
    filt = {"edge_tolerance": float(cfg["edge_tolerance"]), "filter_order": int(cfg["filter_order"])}
    smooth = int(cfg["smooth_bins"])
    t_all = orbits["time"].values
    delays = DelayModel(tdi_delays(orbits, t_all, tdi_cfg["use_ranging_bias"]), fs,
                        delay_order=int(tdi_cfg["delay_order"]))
    mosas = list(labels.MOSAS)
    angles = {"measured": _angles(jitter, "_measured", dws_bias), "true": _angles(jitter, "")}
    if "iv" in methods:
        angles["redundant"] = _angles(jitter, "_redundant", dws_bias)
    if "corrected" in methods:
        angles.update(_noise_only_angles(inputs))
    log.info("estimate %s: bands %s, estimators %s", channel, list(bands), methods)
    dt = t_all - float(measurements.attrs["ttl_drift_epoch"])
    truth = measurements["ttl_coefficients"].sel(mosa=mosas).values.reshape(-1)
    prior = float(measurements.attrs["ttl_magnitude"])
    aa = phasemeter_filter(measurements)

    # data: clock-corrected null-channel rotations on the TDI time grid, with their regressors,
    # on one window common to all rotations (the joint combination pairs their samples)
    t_tdi = tdi["time"].values
    offset = int(np.searchsorted(t_all, t_tdi[0]))
    rotations = channel_rotations(channel, catalogue)
    missing = [r for r in rotations if r not in tdi["channel"].values]
    if missing:
        raise ValueError(f"TDI file lacks channels {missing}; add them to tdi.channels")
    kinds = list(angles)
    eta_sets = np.stack([angles[k][0] for k in kinds])
    phi_sets = np.stack([angles[k][1] for k in kinds])
    built = {}
    for rot in rotations:  # every angle set of a rotation in one pass (shared interpolation weights)
        regs, sl = estimation.build_regressors(catalogue[rot], eta_sets, phi_sets, dt, delays, order,
                                             prefilter=aa)
        # the true-angle regressors feed a diagnostic only: float32 is plenty
        built[rot] = {k: ((regs[i].astype(np.float32) if k == "true" else regs[i].copy()), sl)
                      for i, k in enumerate(kinds)}
        del regs
    del eta_sets, phi_sets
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
    for rot in rotations:
        arrays = {k: reg[:, lo - sl.start: hi - sl.start] for k, (reg, sl) in built[rot].items()}
        arrays["y"] = tdi["tdi"].sel(channel=rot).values[lo - offset: hi - offset]
        vals, sl = ttl_null[rot]
        arrays["noise"] = arrays["y"] - vals[lo - m_off - sl.start: hi - m_off - sl.start]
        design.append(arrays)
    del built, ttl_null

    # band-independent subtraction products: true TTL (from ttl_true), data before, requirement
    xyz = {ch: catalogue[ch] for ch in MICHELSON}
    true_ttl = subtract.tdi_of_eta(xyz, ttl_eta, meas_delays, fs, order)
    req_cfg = cfg["requirement"]
    req_eta = subtract.requirement_eta(t_all.size, fs, seed, float(req_cfg["level"]), float(req_cfg["f_knee"]),
                                       noise.F_MIN)
    series = {f"true_{c}": (v, slice(s.start + m_off, s.stop + m_off)) for c, (v, s) in true_ttl.items()}
    series |= {f"before_{c}": (tdi["tdi"].sel(channel=c).values, slice(offset, offset + t_tdi.size)) for c in MICHELSON}
    series["req"] = subtract.tdi_of_eta({"X": catalogue["X"]}, req_eta, delays, fs, order)["X"]
    asd_kw = {"fmin": float(cfg["asd_band"][0]), "fmax": float(cfg["asd_band"][1])}
    eta_m, phi_m = angles["measured"]

    fits = {}
    for band_name, band in checked.items():
        prepared, nsr_regressor = [], []
        for arrays in design:
            y, a = estimation.prepare(arrays["y"], arrays["measured"], fs, band, **filt)
            true = estimation.prepare(arrays["y"], arrays["true"], fs, band, **filt)[1]
            nsr_regressor.append(np.var(a - true, axis=1) / np.var(true, axis=1))
            del true
            p = {"y": y, "a": a, "noise": estimation.prepare(arrays["noise"], None, fs, band, **filt)[0]}
            if "redundant" in arrays:
                p["z"] = estimation.prepare(arrays["y"], arrays["redundant"], fs, band, **filt)[1]
            if "sim_measured" in arrays:
                sim_a = estimation.prepare(arrays["y"], arrays["sim_measured"], fs, band, **filt)[1]
                sim_e = estimation.prepare(arrays["y"], arrays["sim_noise"], fs, band, **filt)[1]
                p["gram"] = sim_a @ sim_e.T  # E[A^T E] from the independent noise-only realisation
                del sim_a, sim_e
            prepared.append(p)
        results, failed = {}, {}
        for method in methods:
            try:
                ests = [estimation.linear_estimate(p["y"], p["a"], method, noise_gram=p.get("gram"),
                                                 instruments=p.get("z")) for p in prepared]
            except ValueError as exc:  # e.g. the noise Gram as large as the signal: reported, not fatal
                if method == primary:
                    raise
                failed[method] = str(exc)
                continue
            covs = [e.covariance(smooth) for e in ests]
            results[method] = {"ests": ests, "covs": covs,
                               "ivw": estimation.combine_ivw([e.estimate for e in ests], covs),
                               "joint": estimation.combine_joint(ests, smooth)[:2]}
        ls_like = results[primary]["ests"] if primary != "iv" else \
            [estimation.linear_estimate(p["y"], p["a"], "ls") for p in prepared]
        fishers = [estimation.fisher_covariance(e, fs, band, smooth) for e in ls_like]
        edge = estimation.filter_edge(fs, band, int(cfg["filter_order"]), float(cfg["edge_tolerance"]))
        theta_primary = results[primary][combination][0]
        fit_residuals = [p["y"] - theta_primary @ p["a"] for p in prepared]
        diag = {
            "edge": edge,
            "chi2": max(selfcheck.chi2_dof(r, p["noise"], fs, band, smooth, data_rms=float(np.std(p["y"])))
                        for r, p in zip(fit_residuals, prepared)),
            "stationarity": max(selfcheck.stationarity(r) for r in fit_residuals),
            "nsr_regressor": np.array(nsr_regressor),
            "nsr_angle": dws_noise_to_signal(jitter, fs, band, int(cfg["filter_order"]), int(np.ceil(edge * fs))),
            "signal_to_noise": float(np.mean([np.std(p["y"] - e.residual) / np.std(e.residual)
                                               for p, e in zip(prepared, results[primary]["ests"])])),
            "fisher": estimation.combine_ivw([e.estimate for e in ls_like], fishers)[1],
            "failed": failed,
        }
        for r in results.values():  # keep what the product needs, free the spectra
            r["ests"] = [(e.estimate, e.condition_number, e.n_samples) for e in r["ests"]]
        fits[band_name] = (band, results, diag)
        del prepared, ls_like

    # the fitted models of every band, estimator and combination through X, Y, Z in one pass each
    order_keys = [(b, m, c) for b, (_, results, _) in fits.items() for m in results for c in COMBINATIONS]
    thetas = np.array([fits[b][1][m][c][0] for b, m, c in order_keys])
    models = {}
    for ch in MICHELSON:
        vals, sl = estimation.build_regressors(xyz[ch], eta_m, phi_m, dt, delays, order, weights=thetas,
                                             prefilter=aa)
        models[ch] = (vals, sl)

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
            f, req_asd = tdi_asd(common["req"], fs, **asd_kw)
            fixed = {"frequency": f, "requirement": req_asd,
                     "requirement_flat": np.full_like(req_asd, float(req_cfg["flat_level"])),
                     "ttl": np.array([tdi_asd(common[f"true_{c}"], fs, **asd_kw)[1] for c in MICHELSON]),
                     "before": np.array([tdi_asd(common[f"before_{c}"], fs, **asd_kw)[1] for c in MICHELSON])}
        after = np.array([tdi_asd(common[f"before_{c}"] - common[f"est_{c}"], fs, **asd_kw)[1] for c in MICHELSON])
        diag["rx_tx"] = rx_tx_correlation(cov)
        diag["checks"] = _self_checks(diag, fixed, residual, cov, results[primary], prior, cfg["self_checks"])
        out[band_name] = _estimate_dataset(_BandProduct(channel, band_name, band, rotations, results, summary,
                                                        primary, combination, theta, cov, truth, fixed, residual,
                                                        after, diag, dws_bias))
    return out


def _self_checks(diag: Mapping[str, Any], fixed: Mapping[str, np.ndarray], residual: np.ndarray, cov: np.ndarray,
                 primary: Mapping[str, Any], prior: float, bounds: Mapping[str, float]) -> dict[str, Any]:
    """The :mod:`tqpipe.selfcheck` values of the subtracting estimate and their verdict."""
    const = np.array([n.endswith("constant") for n in estimation.parameter_names()])
    values = {
        "chi2": diag["chi2"],
        "stationarity": diag["stationarity"],
        "subtraction_gain": selfcheck.subtraction_gain(fixed["frequency"], fixed["ttl"], residual),
        "sigma_prior": float(np.sqrt(np.diag(cov))[const].max() / prior) if prior > 0 else float("inf"),
        "condition": float(max(e[1] for e in primary["ests"])),
    }
    ok, failed = selfcheck.verdict(values, bounds)
    return {"values": values, "ok": ok, "failed": failed}


@dataclass(frozen=True)
class _BandProduct:
    """What the estimate product of one band is made of (see :func:`estimate_channel`)."""

    channel: str
    band_name: str
    band: tuple[float, float]
    rotations: list[str]
    results: dict            # estimator -> per-rotation estimates, covariances, combinations
    summary: dict            # (estimator, combination) -> (theta, cov, residual ASD, series)
    primary: str
    combination: str
    theta: np.ndarray
    cov: np.ndarray
    truth: np.ndarray
    fixed: dict              # band-independent spectra: frequency, requirement, ttl, before
    residual: np.ndarray
    after: np.ndarray
    diag: dict               # diagnostics and self-checks, incl. fisher and failed estimators
    dws_bias: float


def _estimate_dataset(p: _BandProduct) -> xr.Dataset:
    """The estimate product of one band."""
    channel, band_name, band, rotations, results, summary = (p.channel, p.band_name, p.band, p.rotations,
                                                             p.results, p.summary)
    primary, combination, theta, cov, truth, fixed = p.primary, p.combination, p.theta, p.cov, p.truth, p.fixed
    residual, after, diag, dws_bias = p.residual, p.after, p.diag, p.dws_bias
    fisher, failed = diag["fisher"], diag["failed"]
    mosas = list(labels.MOSAS)
    names = estimation.parameter_names()
    methods = list(results)
    ratio = residual / fixed["requirement"][None, :]
    ratio_flat = residual / fixed["requirement_flat"][None, :]
    sigma = np.sqrt(np.diag(cov))
    err = theta - truth
    const = np.array([n.endswith("constant") for n in names])
    rx_names = [n.replace("_rx_", "_") for n in names if "_rx_" in n]
    coords = {
        "param": ("param", names, cf_attrs("1", "TTL parameter {mosa}_{direction}_{angle}_{term}")),
        "rotation": ("rotation", rotations, cf_attrs("1", "rotation of the null channel used in the fit")),
        "channel": ("channel", list(MICHELSON), cf_attrs("1", "Michelson channel of the subtraction")),
        "frequency": ("frequency", fixed["frequency"], cf_attrs("Hz", "log-bin centre frequency")),
        "mosa": ("mosa", mosas, cf_attrs("1", "MOSA label")),
        "angle": ("angle", ["eta", "phi"], cf_attrs("1", "DWS angle")),
        "estimator": ("estimator", methods, cf_attrs("1", "estimator (tqpipe.estimation.METHODS)")),
        "combination": ("combination", list(COMBINATIONS), cf_attrs("1", "combination over rotations: ivw, joint")),
        "pair": ("pair", rx_names, cf_attrs("1", "RX/TX parameter pair {mosa}_{angle}_{term}")),
    }
    punit = "m rad-1 (constant); m rad-1 s-1 (drift)"
    grid = [[summary[(m, c)] for c in COMBINATIONS] for m in methods]
    req = fixed["requirement"]
    prim = results[primary]
    data = {
        "estimate": (("param",), theta, cf_attrs(punit, f"estimated TTL parameters ({primary}, {combination} over rotations)")),
        "truth": (("param",), truth, cf_attrs(punit, "true TTL parameters")),
        "error": (("param",), err, cf_attrs(punit, "estimate - truth")),
        "sigma": (("param",), sigma, cf_attrs(punit, "1-sigma of the estimate (residual-spectrum sandwich)")),
        "fisher_sigma": (("param",), np.sqrt(np.diag(fisher)), cf_attrs(punit, "Cramer-Rao bound, same data and band (IVW)")),
        "rotation_estimate": (("rotation", "param"), np.array([e[0] for e in prim["ests"]]),
                              cf_attrs(punit, f"{primary} estimate per rotation")),
        "rotation_sigma": (("rotation", "param"), np.array([np.sqrt(np.diag(c)) for c in prim["covs"]]),
                           cf_attrs(punit, "1-sigma per rotation")),
        "condition_number": (("rotation",), np.array([e[1] for e in prim["ests"]]),
                             cf_attrs("1", "condition number of the column-scaled design matrix")),
        "dws_noise_to_signal": (("mosa", "angle"), diag["nsr_angle"],
                                cf_attrs("1", "band-limited variance of DWS sensing noise / true angle")),
        "regressor_noise_to_signal": (("rotation", "param"), diag["nsr_regressor"],
                                      cf_attrs("1", "band-passed variance of (measured - true) regressor / true regressor")),
        "rx_tx_correlation": (("pair",), diag["rx_tx"], cf_attrs("1", "correlation of the RX and TX estimates of one MOSA, angle, term")),
        "method_estimate": (("estimator", "combination", "param"), np.array([[g[0] for g in row] for row in grid]),
                            cf_attrs(punit, "estimate per estimator and combination")),
        "method_sigma": (("estimator", "combination", "param"),
                         np.array([[np.sqrt(np.diag(g[1])) for g in row] for row in grid]),
                         cf_attrs(punit, "1-sigma per estimator and combination (ivw: treats rotations as independent)")),
        "method_residual_asd": (("estimator", "combination", "channel", "frequency"),
                                np.array([[g[2] for g in row] for row in grid]),
                                cf_attrs("m Hz-1/2", "TTL residual ASD per estimator and combination")),
        "method_max_residual_ratio": (("estimator", "combination"),
                                      np.array([[float((g[2] / req[None, :]).max()) for g in row] for row in grid]),
                                      cf_attrs("1", "max residual/requirement per estimator and combination")),
        "method_coefficient_rms_error": (("estimator", "combination"),
                                         np.array([[float(np.sqrt(np.mean((g[0] - truth)[const] ** 2))) for g in row]
                                                   for row in grid]),
                                         cf_attrs("m rad-1", "rms error of the 24 constants per estimator and combination")),
        "residual_asd": (("channel", "frequency"), residual, cf_attrs("m Hz-1/2", "ASD of the TTL residual X_TTL - X_TTL_hat")),
        "ttl_asd": (("channel", "frequency"), fixed["ttl"], cf_attrs("m Hz-1/2", "ASD of the true TTL in the channel")),
        "before_asd": (("channel", "frequency"), fixed["before"], cf_attrs("m Hz-1/2", "ASD of the channel before TTL subtraction")),
        "after_asd": (("channel", "frequency"), after, cf_attrs("m Hz-1/2", "ASD of the channel after TTL subtraction")),
        "requirement_asd": (("frequency",), req, cf_attrs("m Hz-1/2", "0.3 pm/Hz^1/2 x NSF single-link noise through X")),
        "requirement_flat_asd": (("frequency",), fixed["requirement_flat"],
                                 cf_attrs("m Hz-1/2", "flat 0.3 pm/Hz^1/2 in X (the paper's stated threshold)")),
        "residual_ratio": (("channel", "frequency"), ratio, cf_attrs("1", "residual_asd / requirement_asd")),
        "residual_ratio_flat": (("channel", "frequency"), ratio_flat,
                                cf_attrs("1", "residual_asd / requirement_flat_asd")),
        "method_max_residual_ratio_flat": (("estimator", "combination"),
                                           np.array([[float((g[2] / fixed["requirement_flat"][None, :]).max())
                                                      for g in row] for row in grid]),
                                           cf_attrs("1", "max residual / flat requirement per estimator and combination")),
    }
    checks = diag["checks"]
    nsr_const = diag["nsr_regressor"][:, const]
    data["expected_attenuation"] = (("rotation", "param"), 1.0 / (1.0 + diag["nsr_regressor"]),
                                    cf_attrs("1", "expected least-squares attenuation 1/(1 + regressor_noise_to_signal)"))
    attrs = {
        "channel_family": channel, "band": band_name, "band_low": band[0], "band_high": band[1],
        "dws_bias": float(dws_bias),
        "max_residual_ratio": float(ratio.max()),
        "passes": int(ratio.max() < 1.0),
        "max_residual_ratio_flat": float(ratio_flat.max()),
        "passes_flat": int(ratio_flat.max() < 1.0),
        "fit_ok": int(checks["ok"]),
        "failed_checks": ";".join(checks["failed"]),
        **{f"check_{name}": float(value) for name, value in checks["values"].items()},
        "edge": float(diag["edge"]),
        "expected_attenuation_median": float(np.median(1.0 / (1.0 + nsr_const))),
        "observed_attenuation": float(np.dot(theta[const], truth[const]) / np.dot(truth[const], truth[const])),
        "coefficient_rms_error": float(np.sqrt(np.mean(err[const] ** 2))),
        "coefficient_rms_truth": float(np.sqrt(np.mean(truth[const] ** 2))),
        "condition_number_max": float(max(e[1] for e in prim["ests"])),
        "fit_signal_to_noise": diag["signal_to_noise"],
        "regressor_noise_to_signal_median": float(np.median(diag["nsr_regressor"])),
        "rx_tx_correlation_max_abs": float(np.abs(diag["rx_tx"]).max()),
        "n_fit_samples": int(prim["ests"][0][2]),
        "estimator": primary,
        "estimators_not_applicable": "; ".join(f"{m}: {why}" for m, why in failed.items()),
        "combination": {"ivw": "inverse-variance weighted over rotations (treats them as independent)",
                        "joint": "joint GLS over rotations with their shared noise"}[combination],
    }
    return xr.Dataset(data, coords=coords, attrs=attrs)
