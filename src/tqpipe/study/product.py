"""The estimate product of one band as a Dataset: estimates, covariances, residual spectra, checks (``estimate_channel``).

Variables and attributes are described in ``docs/stages.md`` (section 5); every estimator of
the run appears under ``method_*`` for both rotation combinations.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from .. import estimation, labels
from ..estimation import eiv
from .feasibility import bound_variables
from ..io import cf_attrs

log = logging.getLogger(__name__)

MICHELSON = ("X", "Y", "Z")
#: combinations of the rotation estimates: the paper's inverse-variance mean, the joint GLS
COMBINATIONS = ("ivw", "joint")


@dataclass(frozen=True)
class BandProduct:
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
    bounds: dict = field(default_factory=dict)  # label -> feasibility.ProductBound
    model: str = "linear"    # estimation.model: the parameters are parameter_names(model)
    requirement_convention: str = "both"        # what figures draw and headlines use (requirement.convention)
    ttl_quadratic_magnitude: float = 0.0        # second-order TTL in the data (0: linear TTL)


def peak_attrs(ratio: np.ndarray, sigma_asd, requirement: np.ndarray, suffix: str) -> dict:
    """Where the residual/requirement ``ratio`` (channel, bin) peaks (``worst_channel``,
    ``peak_frequency_index``) and the estimate's covariance propagated to the residual there
    over the requirement (``spread_ratio``: the seed-to-seed scatter of the peak ratio the
    fit's own covariance predicts); ``sigma_asd(channel)`` gives that ASD (bin,)."""
    c, k = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    return {f"worst_channel{suffix}": MICHELSON[c], f"peak_frequency_index{suffix}": int(k),
            f"spread_ratio{suffix}": float(sigma_asd(MICHELSON[c])[k] / requirement[c, k])}


def estimate_dataset(p: BandProduct) -> xr.Dataset:
    """The estimate product of one band."""
    names = estimation.parameter_names(p.model)
    const = np.array([n.endswith("constant") for n in names])
    punit = "m rad-1 (constant); m rad-1 s-1 (drift)" + ("; m rad-2 (quadratic)" if p.model != "linear" else "")
    coords = _coordinates(p, names)
    data = _variables(p, const, punit)
    bound_coords, bound_data = bound_variables(p.bounds, p.fixed["requirement"], p.fixed["requirement_flat"])
    coords |= bound_coords
    data |= bound_data
    attrs_fd = _fd_part(p, names, coords, data)
    data |= _diagnostic_variables(p, const, punit)
    attrs = _attributes(p, const, attrs_fd)
    if p.model != "linear":  # the linear model's product keeps its attributes unchanged
        attrs["estimation_model"] = p.model
    if "wiener" in p.diag:  # the direct subtraction's product keeps its variables and attributes unchanged
        wiener_data, wiener_attrs = _wiener_part(p)
        data |= wiener_data
        attrs |= wiener_attrs
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _coordinates(p: BandProduct, names: list[str]) -> dict:
    """The product's coordinates: parameters, rotations, channels, frequencies, estimators."""
    rx_names = [n.replace("_rx_", "_") for n in names if "_rx_" in n]
    coords = {
        "param": ("param", names, cf_attrs("1", "TTL parameter {mosa}_{direction}_{angle}_{term}")),
        "rotation": ("rotation", p.rotations, cf_attrs("1", "rotation of the null channel used in the fit")),
        "channel": ("channel", list(MICHELSON), cf_attrs("1", "Michelson channel of the subtraction")),
        "frequency": ("frequency", p.fixed["frequency"], cf_attrs("Hz", "log-bin centre frequency")),
        "mosa": ("mosa", list(labels.MOSAS), cf_attrs("1", "MOSA label")),
        "angle": ("angle", ["eta", "phi"], cf_attrs("1", "DWS angle")),
        "estimator": ("estimator", list(p.results), cf_attrs("1", "estimator (tqpipe.estimation.ESTIMATORS)")),
        "combination": ("combination", list(COMBINATIONS), cf_attrs("1", "combination over rotations: ivw, joint")),
        "pair": ("pair", rx_names, cf_attrs("1", "RX/TX parameter pair {mosa}_{angle}_{term}")),
    }
    return coords


def _variables(p: BandProduct, const: np.ndarray, punit: str) -> dict:
    """The estimate, its σ and bound, per rotation and per estimator, and the ASDs of the subtraction."""
    primary, combination, theta, cov, truth, fixed, diag = (p.primary, p.combination, p.theta, p.cov, p.truth,
                                                            p.fixed, p.diag)
    residual, after, summary = p.residual, p.after, p.summary
    sigma, err = np.sqrt(np.diag(cov)), theta - truth
    ratio = residual / fixed["requirement"]
    ratio_flat = residual / fixed["requirement_flat"]
    fisher = diag["fisher"]
    grid = [[summary[(m, c)] for c in COMBINATIONS] for m in p.results]
    req = fixed["requirement"]
    prim = p.results[primary]
    data = {
        "estimate": (("param",), theta, cf_attrs(punit, f"estimated TTL parameters ({primary}, {combination} over rotations)")),
        "truth": (("param",), truth, cf_attrs(punit, "true TTL parameters")),
        "error": (("param",), err, cf_attrs(punit, "estimate - truth")),
        "sigma": (("param",), sigma, cf_attrs(punit, "1-sigma of the estimate (residual-spectrum sandwich; fd: "
                                                  "Fisher, with the EIV correction its sandwich)")),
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
                                      np.array([[float((g[2] / req).max()) for g in row] for row in grid]),
                                      cf_attrs("1", "max residual/requirement per estimator and combination")),
        "method_coefficient_rms_error": (("estimator", "combination"),
                                         np.array([[float(np.sqrt(np.mean((g[0] - truth)[const] ** 2))) for g in row]
                                                   for row in grid]),
                                         cf_attrs("m rad-1", "rms error of the 24 constants per estimator and combination")),
        "residual_asd": (("channel", "frequency"), residual, cf_attrs("m Hz-1/2", "ASD of the TTL residual X_TTL - X_TTL_hat")),
        "ttl_asd": (("channel", "frequency"), fixed["ttl"], cf_attrs("m Hz-1/2", "ASD of the true TTL in the channel")),
        "before_asd": (("channel", "frequency"), fixed["before"], cf_attrs("m Hz-1/2", "ASD of the channel before TTL subtraction")),
        "after_asd": (("channel", "frequency"), after, cf_attrs("m Hz-1/2", "ASD of the channel after TTL subtraction")),
        "requirement_asd": (("channel", "frequency"), req,
                            cf_attrs("m Hz-1/2", "per_link_nsf: 0.3 pm/Hz^1/2 x NSF single-link noise through the channel "
                                     "(analytic, mean delays)")),
        "requirement_flat_asd": (("channel", "frequency"), fixed["requirement_flat"],
                                 cf_attrs("m Hz-1/2", "flat: 0.3 pm/Hz^1/2 in the channel itself")),
        "residual_ratio": (("channel", "frequency"), ratio, cf_attrs("1", "residual_asd / requirement_asd")),
        "residual_ratio_flat": (("channel", "frequency"), ratio_flat,
                                cf_attrs("1", "residual_asd / requirement_flat_asd")),
        "method_max_residual_ratio_flat": (("estimator", "combination"),
                                           np.array([[float((g[2] / fixed["requirement_flat"]).max())
                                                      for g in row] for row in grid]),
                                           cf_attrs("1", "max residual / flat requirement per estimator and combination")),
    }
    return data


def _wiener_part(p: BandProduct) -> tuple[dict, dict]:
    """The Wiener subtraction beside the direct one: its gain, residual and after ASDs, and the
    headline ratios of both (``after_over_before_max``: the largest rise of a channel over no
    subtraction at all)."""
    w, fixed = p.diag["wiener"], p.fixed
    data = {
        "wiener_gain": (("channel", "frequency"), w["gain"],
                        cf_attrs("1", "h(f) = 1 - S_inj/S_model of the Wiener subtraction (estimation.subtraction)")),
        "residual_asd_wiener": (("channel", "frequency"), w["residual"],
                                cf_attrs("m Hz-1/2", "ASD of the TTL residual X_TTL - h*X_TTL_hat")),
        "after_asd_wiener": (("channel", "frequency"), w["after"],
                             cf_attrs("m Hz-1/2", "ASD of the channel after the Wiener subtraction")),
    }
    attrs = {"subtraction": "wiener"}
    for suffix, req in (("", fixed["requirement"]), ("_flat", fixed["requirement_flat"])):
        ratio = w["residual"] / req
        attrs[f"max_residual_ratio{suffix}_wiener"] = float(ratio.max())
        attrs[f"passes{suffix}_wiener"] = int(ratio.max() < 1.0)
    attrs["after_over_before_max"] = float((p.after / fixed["before"]).max())
    attrs["after_over_before_max_wiener"] = float((w["after"] / fixed["before"]).max())
    return data, attrs


def _fd_part(p: BandProduct, names: list[str], coords: dict, data: dict) -> dict:
    """fd's band-independent Fisher covariance (into ``coords`` and ``data``) and its attributes."""
    results = p.results
    attrs_fd = {}
    if "fd" in results:  # band-independent: the same fit in every band product
        info = results["fd"]["info"]
        coords["param_b"] = ("param_b", names, cf_attrs("1", "second parameter index of a covariance"))
        data["fd_fisher_covariance"] = (("param", "param_b"), info["fisher"],
                                        cf_attrs("(parameter units)^2", "fd Fisher (Cramer-Rao) covariance, joint over "
                                                 "rotations, in fd_band (not this product's band)"))
        attrs_fd = {"fd_band_low": float(info["band"][0]), "fd_band_high": float(info["band"][1]),
                    "fd_n_bins": int(info["n_bins"]), "fd_iterations": int(info["iterations"]),
                    "fd_window": info["window"], "fd_eiv_corrected": int(info["eiv_corrected"]),
                    "fd_condition_number": float(info["condition"]), "fd_n_channels": int(info["n_channels"])}
    return attrs_fd


def _diagnostic_variables(p: BandProduct, const: np.ndarray, punit: str) -> dict:
    """Attenuation, where the subtraction raises the channel, the errors-in-variables prediction."""
    diag = p.diag
    checks = diag["checks"]
    data = {}
    data["expected_attenuation"] = (("rotation", "param"), 1.0 / (1.0 + diag["nsr_regressor"]),
                                    cf_attrs("1", "one-parameter approximation of the least-squares attenuation, "
                                                  "1/(1 + regressor_noise_to_signal): no cross-terms between "
                                                  "regressors (the multivariate prediction: predicted_projection)"))
    data["subtraction_raises"] = (("channel", "frequency"), np.asarray(checks["raises"], dtype=bool),
                                  cf_attrs("1", "the subtraction raises the channel here: ln(after_asd/before_asd) "
                                                "above subtraction_harm_sigma standard deviations of the ratio"))
    predicted = diag["eiv"][0]
    if predicted is not None:  # NaN is not allowed in a variable: absent when not applicable
        data["eiv_predicted_estimate"] = (("param",), predicted,
                                          cf_attrs(punit, "multivariate errors-in-variables prediction of the LS "
                                                          "estimate, (Sigma_x + Sigma_n)^-1 Sigma_x truth, combined "
                                                          "over rotations like the estimate"))
    return data


def _attributes(p: BandProduct, const: np.ndarray, attrs_fd: dict) -> dict:
    """The product's global attributes: verdicts, peaks, self-checks, attenuation, fit summary."""
    theta, truth, fixed, diag, primary = p.theta, p.truth, p.fixed, p.diag, p.primary
    residual, band = p.residual, p.band
    err = theta - truth
    ratio = residual / fixed["requirement"]
    ratio_flat = residual / fixed["requirement_flat"]
    checks, failed, prim = diag["checks"], diag["failed"], p.results[primary]
    nsr_const = diag["nsr_regressor"][:, const]
    predicted, eiv_note = diag["eiv"]
    observed = float(np.dot(theta[const], truth[const]) / np.dot(truth[const], truth[const]))
    attrs = {
        "channel_family": p.channel, "band": p.band_name, "band_low": band[0], "band_high": band[1],
        "dws_bias": float(p.dws_bias),
        "ttl_quadratic_magnitude": float(p.ttl_quadratic_magnitude),
        "requirement_convention": str(p.requirement_convention),
        "max_residual_ratio": float(ratio.max()),
        "passes": int(ratio.max() < 1.0),
        "max_residual_ratio_flat": float(ratio_flat.max()),
        "passes_flat": int(ratio_flat.max() < 1.0),
        **peak_attrs(ratio, diag["sigma_asd"], fixed["requirement"], ""),
        **peak_attrs(ratio_flat, diag["sigma_asd"], fixed["requirement_flat"], "_flat"),
        "fit_ok": int(checks["ok"]),
        "failed_checks": ";".join(checks["failed"]),
        **{f"check_{name}": float(value) for name, value in checks["values"].items()},
        "glitch_worst": diag["glitch_at"],
        "gap_masked_fraction": float(diag["gaps"][0]),
        "gap_sigma_factor": float(diag["gaps"][1]),
        "edge": float(diag["edge"]),
        "expected_attenuation_median": float(np.median(1.0 / (1.0 + nsr_const))),
        "observed_attenuation": observed,
        "observed_projection": observed,
        "predicted_projection": float("nan") if predicted is None else eiv.projection(predicted, truth, const),
        "predicted_projection_note": eiv_note,
        "coefficient_rms_error": float(np.sqrt(np.mean(err[const] ** 2))),
        "coefficient_rms_truth": float(np.sqrt(np.mean(truth[const] ** 2))),
        "condition_number_max": float(max(e[1] for e in prim["ests"])),
        "fit_signal_to_noise": diag["signal_to_noise"],
        "regressor_noise_to_signal_median": float(np.median(diag["nsr_regressor"])),
        "rx_tx_correlation_max_abs": float(np.abs(diag["rx_tx"]).max()),
        "n_fit_samples": int(prim["ests"][0][2]),
        "estimator": primary,
        **attrs_fd,
        "estimators_not_applicable": "; ".join(f"{m}: {why}" for m, why in failed.items()),
        "combination": {"ivw": "inverse-variance weighted over rotations (treats them as independent)",
                        "joint": "joint GLS over rotations with their shared noise"}[p.combination],
    }
    if p.model != "linear":  # the linear model's product keeps its attributes unchanged
        attrs["estimation_model"] = p.model
    return attrs
