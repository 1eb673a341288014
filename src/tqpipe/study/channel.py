"""One estimation channel end to end: regressors, fits per rotation, combination, subtraction.

``estimate_channel`` takes the products of the earlier stages as Datasets
(:class:`ChannelInputs`) and returns the estimate products of one channel, one per band
(``results/estimates/{mode}_{modulation}_{channel}_{band}.nc``); ``estimate_variant`` is the
single-band form.
The numerics live in :mod:`tqpipe.estimation`; the per-band half (every estimator's fit,
the models in X, Y, Z, the bounds and the products) in :mod:`tqpipe.study.bands`.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from .. import estimation, labels
from .. import gaps
from ..estimation import selfcheck, subtract
from ..physics import phasemeter, quadratic
from ..physics.orbits import tdi_delays
from ..spectra import tdi_asd_averages
from ..tdi.delays import DelayModel
from . import feasibility, reuse
from .bands import ChannelSettings, ChannelState, band_products, gap_weighted, fit_band, noise_products
from .product import COMBINATIONS, MICHELSON

log = logging.getLogger(__name__)

#: the angle sets of the independent noise-only realisation (``corrected``'s and fd's errors-in-variables inputs)
NOISE_ONLY = ("sim_measured", "sim_noise")


def channel_rotations(channel: str, catalogue: Mapping) -> list[str]:
    """Catalogue entries of a channel family: ``C3_14`` -> ``C3_14_r1..r3``; a plain entry
    (e.g. a path-string combination) is its own single member."""
    rot = [f"{channel}_r{k}" for k in (1, 2, 3)]
    if all(r in catalogue for r in rot):
        return rot
    if channel in catalogue:
        return [channel]
    raise ValueError(f"channel {channel!r}: neither it nor {rot} is in the TDI catalogue")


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
                     cfg: Mapping[str, Any], tdi_cfg: Mapping[str, Any], dws_bias: float = 0.0) -> xr.Dataset:
    """Estimate the 48 TTL parameters from ``channel`` in ``band_name`` and subtract in X, Y, Z."""
    return estimate_channel(inputs, catalogue, channel, [band_name], cfg, tdi_cfg, dws_bias)[band_name]


def _noise_only_angles(inputs: ChannelInputs, average: bool = False) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Measured angles and sensing noise of the noise-only realisation (for ``corrected``), of the
    primary readout or (``average``) the mean of both readouts, like the data's."""
    sim, jitter = inputs.noise_only, inputs.jitter
    if sim is None:
        raise ValueError("estimator 'corrected' needs the noise-only jitter product "
                         "(results/jitter/{mode}_noise_only.nc)")
    if sim.attrs.get("mode") != jitter.attrs.get("mode") or sim.sizes["time"] != jitter.sizes["time"]:
        raise ValueError(f"noise-only jitter ({sim.attrs.get('mode')} mode, {sim.sizes['time']} samples) does not "
                         f"belong to the jitter ({jitter.attrs.get('mode')} mode, {jitter.sizes['time']} samples)")
    sim_m, sim_t = _readout(sim, average), _angles(sim, "")
    return {"sim_measured": sim_m, "sim_noise": (sim_m[0] - sim_t[0], sim_m[1] - sim_t[1])}


def _readout(jitter: xr.Dataset, average: bool) -> tuple[np.ndarray, np.ndarray]:
    """The measured angles the estimate uses: the primary readout, or the mean of it and the
    redundant one (independent sensing noise: the noise variance halves)."""
    primary = _angles(jitter, "_measured")
    if not average:
        return primary
    redundant = _angles(jitter, "_redundant")
    return 0.5 * (primary[0] + redundant[0]), 0.5 * (primary[1] + redundant[1])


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


def _fd_options(cfg: Mapping[str, Any], fd_band: tuple[float, float],
                sub_bands: Mapping[str, tuple[float, float]]) -> estimation.FdOptions:
    fd_cfg = cfg["fd"]
    window = fd_cfg["window"]
    return estimation.FdOptions(fd_band, int(fd_cfg["iterations"]), int(cfg["smooth_bins"]),
                                window[0] if len(window) == 1 else tuple(window), sub_bands=tuple(sub_bands.values()))


def _fd_transforms(design: list[dict], fs: float, cfg: Mapping[str, Any], eiv: bool,
                   options: estimation.FdOptions) -> estimation.FdTransforms:
    """fd's transforms of every rotation in ``design`` (with the noise-only realisation's for ``eiv``)."""
    noise = ([d["sim_measured"] for d in design], [d["sim_noise"] for d in design]) if eiv else None
    weights = None
    if "valid" in design[0]:  # the gaps, ramped at their edges (one mask: the channels share their gaps)
        ramp = float(cfg["gap_ramp_periods"]) / options.band[0]
        weights = gaps.ramp_weights(design[0]["valid"], int(round(ramp * fs)))
    return estimation.fd_transforms([d["y"] for d in design], [d["measured"] for d in design], fs, options,
                                    regressor_noise=noise, weights=weights)


def _fd_results(transforms: estimation.FdTransforms, cfg: Mapping[str, Any], n_own: int,
                sub_bands: Mapping[str, tuple[float, float]]) -> dict:
    """The fd estimate over every rotation of ``transforms`` (the channel's own ``n_own`` first), in
    the layout of the linear estimators' results (per-rotation fits: each own rotation alone)."""
    est = estimation.fd_fit(transforms, each_channel=True)
    own = est.channels[:n_own]
    combined = (est.estimate, est.covariance)
    info = {"fisher": est.fisher_covariance, "band": est.band, "n_bins": est.n_bins, "iterations": est.iterations,
            "eiv_corrected": est.eiv_corrected, "condition": est.condition_number,
            "n_channels": len(transforms.y), "window": " ".join(str(w) for w in cfg["fd"]["window"]),
            "duration": est.n_samples / transforms.fs, "variance_factor": est.variance_factor,
            "sub_band_fisher": dict(zip(sub_bands, est.sub_band_fisher)),
            "sensing_normal": ({**dict(zip(sub_bands, est.sub_band_sensing_normal)), "fd": est.sensing_normal}
                               if est.sensing_normal is not None else {}),
            "sensing_scales": feasibility.sensing_scales(**cfg["bound_sensing_scales"])}
    return {"ests": [(e.estimate, e.condition_number, e.n_samples) for e in own],
            "covs": [e.covariance for e in own], "ivw": combined, "joint": combined, "info": info}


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


def _settings(cfg: Mapping[str, Any], tdi_cfg: Mapping[str, Any], bands: Sequence[str], fs: float) -> ChannelSettings:
    checked = {b: estimation.check_band(cfg["bands"][b], fs, name=f"estimation.bands.{b}") for b in bands}
    methods = list(cfg.get("estimators", ["ls"]))
    unknown = [m for m in methods if m not in estimation.ESTIMATORS]
    if unknown or not methods:
        raise ValueError(f"estimation.estimators: {unknown or methods} not among {estimation.ESTIMATORS}")
    primary, combination = cfg.get("subtract_with") or methods[0], cfg.get("combination", "ivw")
    if primary not in methods:
        raise ValueError(f"estimation.subtract_with: {primary!r} is not among estimation.estimators {methods}")
    model = estimation.check_model(cfg.get("model", "linear"))
    if model != "linear" and any(m not in estimation.QUADRATIC_ESTIMATORS for m in methods):
        raise ValueError(f"estimation.model {model!r} supports estimation.estimators "
                         f"{list(estimation.QUADRATIC_ESTIMATORS)} only, got {methods}")
    if combination not in COMBINATIONS:
        raise ValueError(f"estimation.combination must be one of {COMBINATIONS}, got {combination!r}")
    if cfg["dws_readouts"] == "average" and "iv" in methods:
        raise ValueError("estimation.dws_readouts: average leaves iv no independent instrument; leave iv out")
    return ChannelSettings(checked, methods, primary, combination, model, "fd" in methods and bool(cfg["fd"]["eiv_correction"]),
                           int(tdi_cfg["order"]), int(cfg["regressor_order"]),
                           {"edge_tolerance": float(cfg["edge_tolerance"]), "filter_order": int(cfg["filter_order"])},
                           int(cfg["smooth_bins"]), str(cfg["dws_readouts"]), str(cfg["subtraction"]))


def _angle_sets(inputs: ChannelInputs, s: ChannelSettings) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The angle sets the configured estimators read: measured and true always, the redundant
    readout for instruments, the noise-only realisation for a noise Gram or fd's EIV term."""
    # a readout bias leaves the readouts as they were: the loop moves the true angle instead
    average = s.dws_readouts == "average"
    angles = {"measured": _readout(inputs.jitter, average), "true": _angles(inputs.jitter, "")}
    if s.needs("instruments"):
        angles["redundant"] = _angles(inputs.jitter, "_redundant")
    if s.subtraction == "wiener":  # the noise probe: the true angles cancel in the difference
        primary, redundant = _angles(inputs.jitter, "_measured"), _angles(inputs.jitter, "_redundant")
        angles["readout_difference"] = (primary[0] - redundant[0], primary[1] - redundant[1])
    if s.needs("noise_gram") or s.fd_eiv:
        angles.update(_noise_only_angles(inputs, average))
    elif inputs.noise_only is not None:  # the errors-in-variables prediction: the sensing noise alone
        angles["sim_noise"] = _noise_only_angles(inputs, average)["sim_noise"]
    return angles


def _regressor_kinds(ch: ChannelState) -> tuple[list[str], list[str]]:
    """The angle sets through the rotations: (the ones built before fd, the ones only the band fits
    read). Before fd: the measured ones and the noise-only realisation's, whose products are formed
    first and which fd's errors-in-variables term transforms (they are freed before fd's fits).
    Without fd every set is of the first kind (built at once, no fd fit to keep small)."""
    kinds = [k for k in ch.angles if k != "readout_difference"]  # the Wiener probe goes through X, Y, Z only
    if "fd" not in ch.s.methods:
        return kinds, []
    first = [k for k in kinds if k == "measured" or k in NOISE_ONLY]
    return first, [k for k in kinds if k not in first]


def _rotation_regressors(ch: ChannelState, rotations: list[str], kinds: list[str]
                         ) -> dict[str, dict[str, tuple[np.ndarray, slice]]]:
    """The angle sets ``kinds`` through each of ``rotations``, every set of a rotation in one pass
    (the interpolation weights shared: a pass of several sets costs much less than a pass each)."""
    # regressor sets that feed diagnostics only: float32 is plenty
    diagnostic = {"true"} | ({"sim_noise"} if "sim_measured" not in ch.angles else set())
    built = {}
    for rot in rotations:
        # each set in an array of its own: the noise-only realisation's are freed before the
        # fits, whatever else is kept, and a diagnostic set's float64 array once converted
        regs, sl = estimation.channel_regressors(ch.catalogue[rot], ch.filtered, kinds, ch.delays,
                                                 ch.s.reg_order, ch.s.model, separate=True)
        built[rot] = {k: (regs[j].astype(np.float32) if k in diagnostic else regs[j], sl)
                      for j, k in enumerate(kinds)}
        del regs
    ch.filtered.release([k for k in kinds if k not in ("measured", "true")])
    return built


def _add_regressors(ch: ChannelState, design: list[dict], lo: int, kinds: list[str]) -> None:
    """The sets ``kinds`` of the own rotations into ``design``, on its window from ``lo`` (after fd:
    they are not in memory while fd runs)."""
    if not kinds:
        return
    built = _rotation_regressors(ch, ch.rotations, kinds)
    for rot, arrays in zip(ch.rotations, design):
        n = arrays["y"].size
        for k, (reg, sl) in built[rot].items():
            if sl.start > lo or sl.stop < lo + n:  # same chains and delays as the sets of the window
                raise AssertionError(f"{rot}: the {k} regressors do not cover the fit window")
            arrays[k] = reg[:, lo - sl.start: lo - sl.start + n]


def _drop_noise_only(design: list[dict]) -> None:
    """Drop the noise-only realisation's regressors from ``design`` (their pass wrote a block of their
    own: nothing else holds it)."""
    for arrays in design:
        for k in NOISE_ONLY:
            arrays.pop(k, None)


def _design(ch: ChannelState, inputs: ChannelInputs, ttl_null: dict, m_off: int
            ) -> tuple[list[dict[str, np.ndarray]], int]:
    """Per rotation: the clock-corrected data y, its noise (y minus the true TTL) and the regressors,
    on one window common to all rotations (the joint combination pairs their samples); and the
    window's first sample on the orbit grid."""
    tdi, t_tdi = inputs.tdi, inputs.tdi["time"].values
    offset = int(np.searchsorted(ch.t_all, t_tdi[0]))
    # the sets fd reads, for the own rotations and fd's other families alike
    built = _rotation_regressors(ch, ch.rotations + ch.fd_extra, _regressor_kinds(ch)[0])
    lo = max(offset, *(r["measured"][1].start for r in built.values()),
             *(sl.start + m_off for _, sl in ttl_null.values()))
    hi = min(offset + t_tdi.size, *(r["measured"][1].stop for r in built.values()),
             *(sl.stop + m_off for _, sl in ttl_null.values()))
    design = []
    for rot in ch.rotations + ch.fd_extra:
        arrays = {k: reg[:, lo - sl.start: hi - sl.start] for k, (reg, sl) in built[rot].items()}
        arrays["y"] = tdi["tdi"].sel(channel=rot).values[lo - offset: hi - offset]
        if ch.valid is not None:
            arrays["valid"] = ch.valid[lo - offset: hi - offset]
        if rot in ttl_null:
            vals, sl = ttl_null[rot]
            arrays["noise"] = arrays["y"] - vals[lo - m_off - sl.start: hi - m_off - sl.start]
        if ch.bias_shift is not None:  # after the noise: the shift is TTL, not noise
            values, sl = ch.shift_series(ch.catalogue[rot])
            if sl.start > lo or sl.stop < hi:
                raise AssertionError("the bias shift does not cover the fit window")  # same chains, same delays
            arrays["y"] = arrays["y"] + values[0, lo - sl.start: hi - sl.start]
        design.append(arrays)
    return design, lo


def _fd_fit(ch: ChannelState, design: list[dict], cfg: Mapping[str, Any]) -> tuple[dict | None, dict, dict | None]:
    """fd once over the raw rotations, band-independent: (result, failure reasons, bound info).
    The noise-only realisation's regressors leave ``design`` once fd has transformed them, so
    they are freed before its fits."""
    s = ch.s
    if "fd" not in s.methods:
        _drop_noise_only(design)
        return None, {}, None
    # fd's Fisher matrix restricted to each fit band: the Cramér–Rao bound of band-limited data
    fd_lo, fd_hi = estimation.fit_band(cfg["fd"]["band"], float(cfg["fd"]["min_cycles"]), ch.t_all.size / ch.fs, ch.fs)
    inside = {b: band for b, band in s.bands.items() if fd_lo <= band[0] and band[1] <= fd_hi}
    options, transforms = _fd_options(cfg, (fd_lo, fd_hi), inside), None
    try:
        transforms = _fd_transforms(design, ch.fs, cfg, s.fd_eiv, options)
        _drop_noise_only(design)
        fd_result = _fd_results(transforms, cfg, len(ch.rotations), inside)
        return fd_result, {}, fd_result["info"]
    except ValueError as exc:  # e.g. N - G not positive definite: reported, not fatal unless it subtracts
        if s.primary == "fd" or not s.fd_eiv:
            raise
        _drop_noise_only(design)
        # the bound needs no errors-in-variables correction: its Fisher matrix from plain fd
        plain = (transforms.without_regressor_noise() if transforms is not None
                 else _fd_transforms(design, ch.fs, cfg, False, options))
        return None, {"fd": str(exc)}, _fd_results(plain, cfg, len(ch.rotations), inside)["info"]


def _xyz_series(ch: ChannelState, inputs: ChannelInputs, ttl_eta: np.ndarray, meas_delays: DelayModel, m_off: int
                ) -> dict[str, tuple[np.ndarray, slice]]:
    """Band-independent subtraction inputs in X, Y, Z: the true TTL (from ttl_true) and the data before."""
    xyz = {c: ch.catalogue[c] for c in MICHELSON}
    tdi, t_tdi = inputs.tdi, inputs.tdi["time"].values
    offset = int(np.searchsorted(ch.t_all, t_tdi[0]))
    true_ttl = subtract.tdi_of_eta(xyz, ttl_eta, meas_delays, ch.fs, ch.s.order)
    series = {f"true_{c}": (v, slice(s.start + m_off, s.stop + m_off)) for c, (v, s) in true_ttl.items()}
    series |= {f"before_{c}": (tdi["tdi"].sel(channel=c).values, slice(offset, offset + t_tdi.size)) for c in MICHELSON}
    if ch.bias_shift is not None:  # the true TTL and the data in X, Y, Z move alike
        for c in MICHELSON:
            values, sl = ch.shift_series(xyz[c])
            for kind in ("true", "before"):
                series[f"{kind}_{c}"] = subtract.add_aligned(series[f"{kind}_{c}"], (values[0], sl))
    return series


def _glitch(ch: ChannelState, design: list[dict], lo: int, series: dict, window_s: float) -> tuple[float, str]:
    """The glitch self-check over every TDI series the estimate reads (its rotations over the fit
    window, X, Y, Z before subtraction): the largest ratio and where it is."""
    window = max(1, int(round(window_s * ch.fs)))
    named = [(rot, arrays["y"], lo, arrays.get("valid")) for rot, arrays in zip(ch.rotations, design)]
    named += [(c, series[f"before_{c}"][0], series[f"before_{c}"][1].start, ch.valid) for c in MICHELSON]
    worst, where = float("nan"), ""
    for name, x, start, valid in named:
        ratio, k = selfcheck.glitch_ratio(x, window, valid)
        if ratio > worst or (np.isnan(worst) and not np.isnan(ratio)):
            worst, where = ratio, f"{name} at t = {ch.t_all[start + k]:.1f} s"
    if worst > 1.0:
        log.info("largest local power jump %.3g (%s)", worst, where)
    return worst, where


def tdi_valid(tdi: xr.Dataset) -> np.ndarray | None:
    """The TDI product's ``valid`` mask (bool, its time axis), None without gaps."""
    if "valid" not in tdi:
        return None
    valid = tdi["valid"].values.astype(bool)
    if not valid.any():
        raise ValueError("TDI file: its 'valid' mask is false everywhere (instrument.gaps cover the whole record)")
    return valid


def _asd_weights(ch: ChannelState, inputs: ChannelInputs, cfg: Mapping[str, Any]) -> tuple[np.ndarray, slice]:
    """The ramped gap mask the X, Y, Z series are multiplied by before their ASDs, normalised to
    mean square 1 so the ASDs need no further scaling (on the TDI time range of the orbit grid).
    Its ramps last ``gap_ramp_periods`` periods of the lowest ASD bin."""
    n = ch.valid.size
    lowest = float(tdi_asd_averages(n, ch.fs, fmin=float(cfg["asd_band"][0]), fmax=float(cfg["asd_band"][1]))[0][0])
    ramp_s = float(cfg["gap_ramp_periods"]) / lowest
    w = gaps.ramp_weights(ch.valid, int(round(ramp_s * ch.fs)))
    offset = int(np.searchsorted(ch.t_all, inputs.tdi["time"].values[0]))
    log.info("gaps: %.3g %% of the TDI record masked for the ASDs (ramps of %.0f s)",
             100 * gaps.masked_fraction(w), ramp_s)
    return w / np.sqrt(np.mean(w**2)), slice(offset, offset + w.size)


def estimate_channel(inputs: ChannelInputs, catalogue: Mapping, channel: str, bands: Sequence[str],
                     cfg: Mapping[str, Any], tdi_cfg: Mapping[str, Any], dws_bias: float = 0.0,
                     shared: dict | None = None) -> dict[str, xr.Dataset]:
    """One estimate product per band in ``bands`` from the same channel.

    Everything that does not depend on the band is computed once: the regressors of the
    channel's rotations, the true TTL, the channel before subtraction and the requirement
    curve (and their ASDs). The estimated TTL in X, Y, Z is the fitted model pushed through
    each channel in one pass (:func:`estimation.build_regressors` with ``weights``).

    Every time-domain estimator of ``cfg["estimators"]`` (:data:`estimation.METHODS`) is combined
    over the rotations both ways (``ivw``: the paper's inverse-variance mean; ``joint``: GLS
    with the shared noise). ``fd`` (:func:`estimation.fd_estimate`) is fitted once, jointly
    over the raw rotations (and those of ``cfg["fd"]["joint_channels"]``) in
    ``cfg["fd"]["band"]``, and stored in every band's product under both combination labels
    (its joint fit is the combination). ``cfg["subtract_with"]`` (None: ``cfg["estimators"][0]``)
    with ``cfg["combination"]`` is the estimate used for the subtraction and the headline
    numbers. ``corrected`` and fd's EIV term take the noise-only simulation from
    ``inputs.noise_only``. ``shared`` (a dict the caller keeps for the other channels of the
    same inputs, configuration and DWS bias, :mod:`tqpipe.study.reuse`): what does not depend on
    the null channel (the angle sets and their filtering, the series in X, Y, Z, their spectra
    and the bound's) is computed once for all of them.
    """
    orbits, measurements = inputs.orbits, inputs.measurements
    fs = float(orbits.attrs["sampling_rate"])
    s = _settings(cfg, tdi_cfg, bands, fs)
    fd_extra = _fd_extra_rotations(cfg, channel, catalogue) if "fd" in s.methods else []
    t_all = orbits["time"].values
    ltt = tdi_delays(orbits, t_all, tdi_cfg["use_ranging_bias"])
    delays = DelayModel(ltt, fs, delay_order=int(tdi_cfg["delay_order"]))
    # the angle sets, their filtering and the series in X, Y, Z do not depend on the null channel
    angle_key = ("angle_sets", s.dws_readouts, s.subtraction, s.needs("instruments"), s.needs("noise_gram"), s.fd_eiv)
    angles = reuse.once(shared, angle_key, lambda: _angle_sets(inputs, s))
    log.info("estimate %s: bands %s, estimators %s", channel, list(bands), s.methods)
    dt = t_all - float(measurements.attrs["ttl_drift_epoch"])
    truth = _truth(measurements, s.model)
    bias_shift = quadratic.operating_point_shift(measurements, float(dws_bias))
    if bias_shift is not None:  # the coupling the data now carry
        truth = truth + np.concatenate([bias_shift, np.zeros(truth.size - bias_shift.size)])
        log.info("DWS bias %g rad: linear constants shift by up to %.3g m/rad", dws_bias, np.abs(bias_shift).max())
    rotations = channel_rotations(channel, catalogue)
    missing = [r for r in rotations + fd_extra if r not in inputs.tdi["channel"].values]
    if missing:
        raise ValueError(f"TDI file lacks channels {missing}; add them to tdi.channels")
    aa = phasemeter_filter(measurements)
    # every angle set passes the phasemeter filter once, for all rotations and X, Y, Z (and the
    # job's other null channels: a set released after its rotations is filtered again when asked for)
    filtered = reuse.once(shared, ("filtered_angles", *angle_key), lambda: estimation.FilteredAngles(angles, dt, aa))
    ch = ChannelState(s, catalogue, rotations, fd_extra, fs, t_all, ltt, delays, angles, filtered, dt, aa,
                      bias_shift, channel, dws_bias, valid=tdi_valid(inputs.tdi), shared=shared)
    # the noise the null channel carries: the channel minus its true TTL (the self-checks' model)
    m_off = int(np.searchsorted(t_all, measurements["time"].values[0]))
    meas_delays = delays.sliced(slice(m_off, m_off + measurements.sizes["time"]))
    ttl_eta = measurements["ttl_true"].sel(mosa=list(labels.MOSAS)).values
    ttl_null = subtract.tdi_of_eta({r: catalogue[r] for r in rotations}, ttl_eta, meas_delays, fs, s.order)
    design, lo = _design(ch, inputs, ttl_null, m_off)
    del ttl_null
    # the noise-only realisation's band-passed products first: fd frees its regressors
    noise = {name: noise_products(ch, design[:len(rotations)], band) for name, band in s.bands.items()}
    fd_result, fd_failed, bound_info = _fd_fit(ch, design, cfg)  # its transforms freed before the bands
    design = design[:len(rotations)]
    _add_regressors(ch, design, lo, _regressor_kinds(ch)[1])
    series = ch.once(("xyz_series", s.order), lambda: _xyz_series(ch, inputs, ttl_eta, meas_delays, m_off))
    ch.glitch = _glitch(ch, design, lo, series, float(cfg["self_checks"]["glitch_window"]))
    if ch.valid is not None:
        ch.asd_weights = _asd_weights(ch, inputs, cfg)
        series = {k: gap_weighted(v, ch) for k, v in series.items()}
    fits = {name: fit_band(ch, design, band, fd_result, fd_failed, truth, inputs.jitter, noise[name])
            for name, band in s.bands.items()}
    del design
    return band_products(ch, fits, series, truth, bound_info, cfg, measurements)


