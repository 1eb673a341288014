"""One estimation channel end to end: regressors, fits per rotation, combination, subtraction.

``estimate_channel`` takes the products of the earlier stages as Datasets and returns the
estimate products of one channel, one per band
(``results/estimates/{mode}_{modulation}_{channel}_{band}.nc``, DESIGN §7);
``estimate_variant`` is the single-band form.
The numerics live in :mod:`tqpipe.estimate` and :mod:`tqpipe.subtract`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import xarray as xr

from . import estimate, labels, noise, subtract
from .io import cf_attrs
from .orbits import tdi_delays
from .spectra import tdi_asd
from .tdi.delays import DelayModel

MICHELSON = ("X", "Y", "Z")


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
        sig = estimate.bandpass(true, fs, band, order)[:, edge:-edge]
        err = estimate.bandpass(meas - true, fs, band, order)[:, edge:-edge]
        out[:, a] = err.var(axis=1) / sig.var(axis=1)
    return out


def estimate_variant(orbits: xr.Dataset, jitter: xr.Dataset, measurements: xr.Dataset, tdi: xr.Dataset,
                     catalogue: Mapping, channel: str, band_name: str, cfg: Mapping[str, Any],
                     tdi_cfg: Mapping[str, Any], seed: int, dws_bias: float = 0.0) -> xr.Dataset:
    """Estimate the 48 TTL parameters from ``channel`` in ``band_name`` and subtract in X, Y, Z."""
    return estimate_channel(orbits, jitter, measurements, tdi, catalogue, channel, [band_name], cfg, tdi_cfg,
                            seed, dws_bias)[band_name]


def estimate_channel(
    orbits: xr.Dataset,
    jitter: xr.Dataset,
    measurements: xr.Dataset,
    tdi: xr.Dataset,
    catalogue: Mapping,
    channel: str,
    bands: Sequence[str],
    cfg: Mapping[str, Any],
    tdi_cfg: Mapping[str, Any],
    seed: int,
    dws_bias: float = 0.0,
) -> dict[str, xr.Dataset]:
    """One estimate product per band in ``bands`` from the same channel.

    Everything that does not depend on the band is computed once: the regressors of the
    channel's rotations, the true TTL, the channel before subtraction and the requirement
    curve (and their ASDs). The estimated TTL in X, Y, Z is the fitted model pushed through
    each channel in one pass (:func:`estimate.build_regressors` with ``weights``).
    """
    fs = float(orbits.attrs["sampling_rate"])
    checked = {b: estimate.check_band(cfg["bands"][b], fs, name=f"estimation.bands.{b}") for b in bands}
    order = int(tdi_cfg["order"])
    t_all = orbits["time"].values
    delays = DelayModel(tdi_delays(orbits, t_all, tdi_cfg["use_ranging_bias"]), fs,
                        delay_order=int(tdi_cfg["delay_order"]))
    mosas = list(labels.MOSAS)
    eta_m = jitter["dws_eta_measured"].sel(mosa=mosas).values + dws_bias
    phi_m = jitter["dws_phi_measured"].sel(mosa=mosas).values + dws_bias
    for name, arr in (("dws_eta_measured", eta_m), ("dws_phi_measured", phi_m)):
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"jitter variable {name!r} contains NaN or inf; no fit attempted")
    dt = t_all - float(measurements.attrs["ttl_drift_epoch"])
    truth = measurements["ttl_coefficients"].sel(mosa=mosas).values.reshape(-1)

    # data: clock-corrected null-channel rotations on the TDI time grid, with their regressors
    t_tdi = tdi["time"].values
    offset = int(np.searchsorted(t_all, t_tdi[0]))
    rotations = channel_rotations(channel, catalogue)
    missing = [r for r in rotations if r not in tdi["channel"].values]
    if missing:
        raise ValueError(f"TDI file lacks channels {missing}; add them to tdi.channels")
    design = []
    for rot in rotations:
        reg, sl = estimate.build_regressors(catalogue[rot], eta_m, phi_m, dt, delays, fs, order)
        lo, hi = max(sl.start, offset), min(sl.stop, offset + t_tdi.size)
        design.append((tdi["tdi"].sel(channel=rot).values[lo - offset: hi - offset], reg[:, lo - sl.start: hi - sl.start]))
        del reg

    # band-independent subtraction products: true TTL (from ttl_true), data before, requirement
    xyz = {ch: catalogue[ch] for ch in MICHELSON}
    m_off = int(np.searchsorted(t_all, measurements["time"].values[0]))
    meas_delays = delays.sliced(slice(m_off, m_off + measurements.sizes["time"]))
    true_ttl = subtract.tdi_of_eta(xyz, measurements["ttl_true"].sel(mosa=mosas).values, meas_delays, fs, order)
    req_cfg = cfg["requirement"]
    req_eta = subtract.requirement_eta(t_all.size, fs, seed, float(req_cfg["level"]), float(req_cfg["f_knee"]),
                                       noise.F_MIN)
    series = {f"true_{c}": (v, slice(s.start + m_off, s.stop + m_off)) for c, (v, s) in true_ttl.items()}
    series |= {f"before_{c}": (tdi["tdi"].sel(channel=c).values, slice(offset, offset + t_tdi.size)) for c in MICHELSON}
    series["req"] = subtract.tdi_of_eta({"X": catalogue["X"]}, req_eta, delays, fs, order)["X"]
    asd_kw = {"fmin": float(cfg["asd_band"][0]), "fmax": float(cfg["asd_band"][1])}

    out = {}
    fixed = None
    for band_name, band in checked.items():
        fits = [estimate.fit(y, a, fs, band, edge=float(cfg["edge"]), filter_order=int(cfg["filter_order"]),
                             smooth_bins=int(cfg["smooth_bins"])) for y, a in design]
        theta, cov = estimate.combine_ivw([f.estimate for f in fits], [f.covariance for f in fits])
        fisher = estimate.combine_ivw([f.estimate for f in fits], [f.fisher_covariance for f in fits])[1]
        est = {}
        for c in MICHELSON:
            model, sl = estimate.build_regressors(xyz[c], eta_m, phi_m, dt, delays, fs, order, weights=theta)
            est[f"est_{c}"] = (model[0], sl)
        common, _ = subtract.align({**series, **est})
        if fixed is None:  # the same common range for every band: same channels, same delays
            f, req_asd = tdi_asd(common["req"], fs, **asd_kw)
            fixed = {"frequency": f, "requirement": req_asd,
                     "ttl": np.array([tdi_asd(common[f"true_{c}"], fs, **asd_kw)[1] for c in MICHELSON]),
                     "before": np.array([tdi_asd(common[f"before_{c}"], fs, **asd_kw)[1] for c in MICHELSON])}
        residual = np.array([tdi_asd(common[f"true_{c}"] - common[f"est_{c}"], fs, **asd_kw)[1] for c in MICHELSON])
        after = np.array([tdi_asd(common[f"before_{c}"] - common[f"est_{c}"], fs, **asd_kw)[1] for c in MICHELSON])
        nsr = dws_noise_to_signal(jitter, fs, band, int(cfg["filter_order"]), int(float(cfg["edge"]) * fs))
        out[band_name] = _estimate_dataset(channel, band_name, band, rotations, fits, theta, cov, fisher, truth,
                                           fixed, residual, after, nsr, dws_bias)
    return out


def _estimate_dataset(channel, band_name, band, rotations, fits, theta, cov, fisher, truth, fixed, residual, after,
                      nsr, dws_bias) -> xr.Dataset:
    """The estimate product of one band (DESIGN §7)."""
    mosas = list(labels.MOSAS)
    names = estimate.parameter_names()
    ratio = residual / fixed["requirement"][None, :]
    sigma = np.sqrt(np.diag(cov))
    err = theta - truth
    const = np.array([n.endswith("constant") for n in names])
    coords = {
        "param": ("param", names, cf_attrs("1", "TTL parameter {mosa}_{direction}_{angle}_{term}")),
        "rotation": ("rotation", rotations, cf_attrs("1", "rotation of the null channel used in the fit")),
        "channel": ("channel", list(MICHELSON), cf_attrs("1", "Michelson channel of the subtraction")),
        "frequency": ("frequency", fixed["frequency"], cf_attrs("Hz", "log-bin centre frequency")),
        "mosa": ("mosa", mosas, cf_attrs("1", "MOSA label")),
        "angle": ("angle", ["eta", "phi"], cf_attrs("1", "DWS angle")),
    }
    punit = "m rad-1 (constant); m rad-1 s-1 (drift)"
    data = {
        "estimate": (("param",), theta, cf_attrs(punit, "estimated TTL parameters (inverse-variance mean over rotations)")),
        "truth": (("param",), truth, cf_attrs(punit, "true TTL parameters")),
        "error": (("param",), err, cf_attrs(punit, "estimate - truth")),
        "sigma": (("param",), sigma, cf_attrs(punit, "1-sigma of the combined estimate (residual-spectrum sandwich, IVW)")),
        "fisher_sigma": (("param",), np.sqrt(np.diag(fisher)), cf_attrs(punit, "Cramer-Rao bound, same data and band (IVW)")),
        "rotation_estimate": (("rotation", "param"), np.array([f.estimate for f in fits]), cf_attrs(punit, "estimate per rotation")),
        "rotation_sigma": (("rotation", "param"), np.array([f.sigma for f in fits]), cf_attrs(punit, "1-sigma per rotation")),
        "condition_number": (("rotation",), np.array([f.condition_number for f in fits]),
                             cf_attrs("1", "condition number of the column-scaled design matrix")),
        "dws_noise_to_signal": (("mosa", "angle"), nsr, cf_attrs("1", "band-limited variance of DWS sensing noise / true angle")),
        "residual_asd": (("channel", "frequency"), residual, cf_attrs("m Hz-1/2", "ASD of the TTL residual X_TTL - X_TTL_hat")),
        "ttl_asd": (("channel", "frequency"), fixed["ttl"], cf_attrs("m Hz-1/2", "ASD of the true TTL in the channel")),
        "before_asd": (("channel", "frequency"), fixed["before"], cf_attrs("m Hz-1/2", "ASD of the channel before TTL subtraction")),
        "after_asd": (("channel", "frequency"), after, cf_attrs("m Hz-1/2", "ASD of the channel after TTL subtraction")),
        "requirement_asd": (("frequency",), fixed["requirement"], cf_attrs("m Hz-1/2", "0.3 pm/Hz^1/2 x NSF single-link noise through X")),
        "residual_ratio": (("channel", "frequency"), ratio, cf_attrs("1", "residual_asd / requirement_asd")),
    }
    attrs = {
        "channel_family": channel, "band": band_name, "band_low": band[0], "band_high": band[1],
        "dws_bias": float(dws_bias),
        "max_residual_ratio": float(ratio.max()),
        "passes": int(ratio.max() < 1.0),
        "coefficient_rms_error": float(np.sqrt(np.mean(err[const] ** 2))),
        "coefficient_rms_truth": float(np.sqrt(np.mean(truth[const] ** 2))),
        "condition_number_max": float(max(f.condition_number for f in fits)),
        "fit_signal_to_noise": float(np.mean([f.signal_rms / f.residual_rms for f in fits])),
        "n_fit_samples": int(fits[0].n_samples),
        "combination": "inverse-variance weighted over rotations (treats them as independent)",
    }
    return xr.Dataset(data, coords=coords, attrs=attrs)
