r"""``results/gw.csv``: what a gravitational-wave signal does to the TTL estimate, and what the
subtraction does to the signal (config ``gw:``; physics in :mod:`tqpipe.physics.gw`).

The data carry the signal (the measurement stage added it). The paired run without it is made
in the same job, with the same noise: TDI is linear in the interferometers, so the TDI of a
measurement product holding the GW alone (:func:`tqpipe.physics.gw.gw_only_measurements`,
same frequency plan, delays and settings) is the signal's part :math:`g_c` of every channel
*c*, and the data without the signal are :math:`y_c - g_c` (exact to rounding; tested).

Reported (:func:`gw_rows`):

* **leakage** of the GW into each null channel of the TDI product: :math:`\mathrm{rms}(g_c) /
  \mathrm{rms}(g_X)`, and the GW's SNR in that channel (below);
* **coefficient shift**: the estimate of the configured variant (``gw.report``) from the data
  with and without the signal, :math:`(\hat\theta_{\rm with} - \hat\theta_{\rm without}) /
  \sigma_{\rm without}` per parameter and its largest magnitude;
* **X before and after the subtraction**: the injected signal's peak amplitude in X,
  :math:`a_X = \sqrt{2\,\overline{g_X^2}}`; the amplitude recovered from the data by a
  Hann-windowed least-squares projection on the known template,
  :math:`\hat a = a_X \sum w x g_X / \sum w g_X^2` with
  :math:`\sigma_{\hat a} = a_X \sqrt{S_n(f_0) f_s/2 \, \sum w^2 g_X^2} / \sum w g_X^2`, for
  :math:`x = X` before and :math:`x = X - \hat\theta_{\rm with}\cdot R_X` after the subtraction;
  the noise-free retention :math:`\langle g_X - \Delta\hat\theta\cdot R_X, g_X\rangle /
  \langle g_X, g_X\rangle` (what the subtraction takes of the signal, the noise cancelling
  between the paired runs); and the matched-filter SNR
  :math:`\rho = \sqrt{2 \int g^2\,dt / S_n(f_0)}` (a narrow-band signal, one-sided noise PSD
  :math:`S_n` at the source frequency from Welch's method on the data minus the signal).
"""

from __future__ import annotations

import csv
import io as _io
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import scipy.signal
import xarray as xr

from .. import estimation, labels
from ..physics import gw
from ..physics.orbits import tdi_delays
from ..tdi import TdiSettings, run_tdi
from ..tdi.delays import DelayModel
from .channel import ChannelInputs, estimate_variant, phasemeter_filter
from .product import MICHELSON

log = logging.getLogger(__name__)

#: columns of results/gw.csv
COLUMNS = ("kind", "item", "value", "sigma", "unit")
#: acceptance bounds reported in the table (the reference binary must stay below both)
SHIFT_BOUND_SIGMA = 0.1
AMPLITUDE_BOUND = 0.01
#: Welch segments hold this many periods of the source (bins f0/25 wide) ...
WELCH_CYCLES = 25
#: ... and S_n(f0) averages the bins within this fraction of f0 (at least 1.5 bins)
PSD_HALF_WIDTH = 0.1


@dataclass(frozen=True)
class GwComparison:
    """Everything :func:`gw_rows` tabulates (see the module docstring)."""

    source: gw.GalacticBinary
    variant: str
    leakage: dict[str, float]
    null_snr: dict[str, float]
    params: list[str]
    shift: np.ndarray           # (θ_with − θ_without) / σ_without
    x_amplitude: float          # a_X (m)
    before: tuple[float, float, float]  # (â, σ_â, SNR) before the subtraction
    after: tuple[float, float, float]   # the same after it
    retention: float            # noise-free signal kept by the subtraction
    estimate: xr.Dataset | None = None  # the estimate product from the data with the signal


def signal_tdi(inputs: ChannelInputs, gw_cfg: Mapping[str, Any], orbit_cfg: Mapping[str, Any] | None,
               tdi_cfg: Mapping[str, Any], catalogue: Mapping) -> xr.Dataset:
    """The TDI channels of ``inputs.tdi`` evaluated on the GW alone (same delays, settings, gaps)."""
    meas = gw.gw_only_measurements(inputs.measurements, inputs.orbits, gw_cfg, orbit_cfg)
    fs = float(inputs.orbits.attrs["sampling_rate"])
    ltt = tdi_delays(inputs.orbits, meas["time"].values, bool(tdi_cfg["use_ranging_bias"]))
    channels = [str(c) for c in inputs.tdi["channel"].values]
    out = run_tdi(meas, ltt, fs, channels, TdiSettings.from_config(tdi_cfg), catalogue=dict(catalogue))
    if not np.array_equal(out["time"].values, inputs.tdi["time"].values):
        raise ValueError("the GW's TDI channels are not on the TDI product's time grid (was it made with other "
                         "tdi settings?)")
    return out


def without_signal(tdi: xr.Dataset, signal: xr.Dataset) -> xr.Dataset:
    """The TDI product minus the signal's part of every channel (corrected and uncorrected)."""
    out = tdi.copy()
    for name in ("tdi", "tdi_uncorrected"):
        out[name] = tdi[name].copy(data=tdi[name].values - signal[name].sel(channel=tdi["channel"]).values)
    return out


def noise_psd_at(x: np.ndarray, fs: float, f0: float, valid: np.ndarray | None = None) -> float:
    """One-sided PSD (m²/Hz) of the noise series ``x`` at ``f0``: Welch (Hann, half overlap,
    segments of :data:`WELCH_CYCLES` periods or a quarter of the series), averaged over the
    bins within :data:`PSD_HALF_WIDTH` × f0 (at least 1.5 bins) of ``f0``."""
    if valid is not None:  # gaps: the recorded samples' power (zeros would lower it)
        x = x * valid / np.sqrt(max(np.mean(valid), 1e-12))
    nseg = int(min(x.size // 4, round(WELCH_CYCLES * fs / f0)))
    if nseg < 8:
        raise ValueError(f"series of {x.size} samples too short for a PSD at {f0:g} Hz")
    f, p = scipy.signal.welch(x, fs=fs, window="hann", nperseg=nseg, detrend="linear")
    near = np.abs(f - f0) <= max(PSD_HALF_WIDTH * f0, 1.5 * fs / nseg)
    return float(np.mean(p[near]))


def snr(g: np.ndarray, fs: float, psd: float) -> float:
    r"""Matched-filter SNR of the narrow-band signal ``g`` in noise of one-sided PSD ``psd``:
    :math:`\sqrt{2\sum g^2 / (f_s S_n)}`."""
    return float(np.sqrt(2.0 * np.sum(g**2) / fs / psd))


def amplitude_fit(x: np.ndarray, g: np.ndarray, fs: float, psd: float, valid: np.ndarray | None = None
                  ) -> tuple[float, float]:
    """(â, σ_â) of ``x = â g + n`` in units of ``g``'s amplitude: Hann-windowed projection (the
    window keeps the red noise far from f0 off the estimate), σ from the noise PSD at f0."""
    w = scipy.signal.windows.hann(x.size, sym=False)
    if valid is not None:
        w = w * valid
    norm = np.sum(w * g * g)
    if not norm > 0:
        raise ValueError("the GW template in X is zero: no amplitude to fit")
    est = float(np.sum(w * x * g) / norm)
    sigma = float(np.sqrt(psd * fs / 2.0 * np.sum(w * w * g * g)) / norm)
    return est, sigma


def _readout(jitter: xr.Dataset, readouts: str) -> tuple[np.ndarray, np.ndarray]:
    """(eta, phi) (6, n) the estimate's regressors are built from (``estimation.dws_readouts``):
    the primary readout, or the mean of it and the redundant one."""
    mosas = list(labels.MOSAS)
    out = [jitter[f"dws_{a}_measured"].sel(mosa=mosas).values for a in ("eta", "phi")]
    if readouts == "average":
        out = [0.5 * (x + jitter[f"dws_{a}_redundant"].sel(mosa=mosas).values) for x, a in zip(out, ("eta", "phi"))]
    elif readouts != "primary":
        raise ValueError(f"estimation.dws_readouts: unknown value {readouts!r}")
    return out[0], out[1]


def _x_models(inputs: ChannelInputs, thetas: np.ndarray, model: str, tdi_cfg: Mapping[str, Any],
              reg_order: int, catalogue: Mapping, readouts: str = "primary") -> tuple[np.ndarray, slice]:
    r""":math:`\theta_k\cdot R_X` for every row of ``thetas`` (K, P): the TTL model in X as the
    estimate builds it for the direct subtraction (the measured angles of ``readouts`` through the
    phasemeter filter and X), on the orbit grid."""
    orbits, jitter, meas = inputs.orbits, inputs.jitter, inputs.measurements
    fs = float(orbits.attrs["sampling_rate"])
    t_all = orbits["time"].values
    delays = DelayModel(tdi_delays(orbits, t_all, bool(tdi_cfg["use_ranging_bias"])), fs,
                        delay_order=int(tdi_cfg["delay_order"]))
    angles = {"measured": _readout(jitter, readouts)}
    filtered = estimation.FilteredAngles(angles, t_all - float(meas.attrs["ttl_drift_epoch"]),
                                         phasemeter_filter(meas))
    return estimation.channel_regressors(catalogue["X"], filtered, ["measured"], delays, reg_order, model,
                                         weights=thetas)


def _x_after(inputs: ChannelInputs, signal: xr.Dataset, thetas: np.ndarray, est_cfg: Mapping[str, Any],
             tdi_cfg: Mapping[str, Any], catalogue: Mapping) -> dict[str, np.ndarray]:
    """X (data), g_X (signal) and the X models of ``thetas`` on their common samples."""
    models, sl = _x_models(inputs, thetas, est_cfg.get("model", "linear"), tdi_cfg, int(est_cfg["regressor_order"]),
                           catalogue, str(est_cfg.get("dws_readouts", "primary")))
    t_all, t_tdi = inputs.orbits["time"].values, inputs.tdi["time"].values
    offset = int(np.searchsorted(t_all, t_tdi[0]))
    lo, hi = max(sl.start, offset), min(sl.stop, offset + t_tdi.size)
    out = {"x": inputs.tdi["tdi"].sel(channel="X").values[lo - offset: hi - offset],
           "g": signal["tdi"].sel(channel="X").values[lo - offset: hi - offset],
           "models": models[:, lo - sl.start: hi - sl.start]}
    if "valid" in inputs.tdi:
        out["valid"] = inputs.tdi["valid"].values[lo - offset: hi - offset].astype(float)
    return out


def _x_numbers(series: Mapping[str, np.ndarray], fs: float, f0: float
               ) -> tuple[float, tuple, tuple, float]:
    """a_X, (â, σ, SNR) before and after the subtraction, and the noise-free retention."""
    x, g, valid = series["x"], series["g"], series.get("valid")
    model_with, model_shift = series["models"]
    out = []
    for data in (x, x - model_with):
        psd = noise_psd_at(data - g, fs, f0, valid)
        est, sigma = amplitude_fit(data, g, fs, psd, valid)
        out.append((est, sigma, snr(g if valid is None else g * valid, fs, psd)))
    kept = g - model_shift
    retention = float(np.sum(kept * g) / np.sum(g * g))
    return float(np.sqrt(2.0 * np.mean(g**2))), out[0], out[1], retention


def compare(inputs: ChannelInputs, catalogue: Mapping, gw_cfg: Mapping[str, Any],
            orbit_cfg: Mapping[str, Any] | None, est_cfg: Mapping[str, Any], tdi_cfg: Mapping[str, Any],
            variant: str = "") -> GwComparison:
    """Estimate with and without the signal (``gw_cfg["report"]``'s channel and band) and
    measure the signal in X and in the null channels; ``inputs`` carry the signal."""
    rep = gw_cfg["report"]
    src = gw.GalacticBinary.from_config(gw_cfg, orbit_cfg)
    fs = float(inputs.orbits.attrs["sampling_rate"])
    signal = signal_tdi(inputs, gw_cfg, orbit_cfg, tdi_cfg, catalogue)
    quiet = without_signal(inputs.tdi, signal)
    valid = inputs.tdi["valid"].values.astype(float) if "valid" in inputs.tdi else None
    g_x = signal["tdi"].sel(channel="X").values
    leakage, null_snr = {}, {}
    for c in null_channels([str(c) for c in inputs.tdi["channel"].values]):
        g_c = signal["tdi"].sel(channel=c).values
        leakage[c] = float(np.sqrt(np.mean(g_c**2) / np.mean(g_x**2)))
        null_snr[c] = snr(g_c, fs, noise_psd_at(quiet["tdi"].sel(channel=c).values, fs, src.frequency, valid))
    with_ = estimate_variant(inputs, catalogue, rep["channel"], rep["band"], est_cfg, tdi_cfg)
    without = estimate_variant(replace(inputs, tdi=quiet), catalogue, rep["channel"], rep["band"], est_cfg,
                               tdi_cfg)
    theta_w, theta_0 = with_["estimate"].values, without["estimate"].values
    shift = (theta_w - theta_0) / without["sigma"].values
    series = _x_after(inputs, signal, np.stack([theta_w, theta_w - theta_0]), est_cfg, tdi_cfg, catalogue)
    amp, before, after, retention = _x_numbers(series, fs, src.frequency)
    log.info("GW %s: coefficients move by up to %.3g sigma; X amplitude %.4g m, recovered %.4f +- %.4f before, "
             "%.4f +- %.4f after the subtraction (SNR %.3g -> %.3g); noise-free retention %.6f", src.name,
             np.abs(shift).max(), amp, before[0], before[1], after[0], after[1], before[2], after[2], retention)
    return GwComparison(src, variant or f"{rep['channel']}_{rep['band']}", leakage, null_snr,
                        [str(p) for p in with_["param"].values], shift, amp, before, after, retention, with_)


def gw_rows(cmp: GwComparison) -> list[dict[str, str]]:
    """The rows of ``results/gw.csv`` (:data:`COLUMNS`; module docstring)."""
    src = cmp.source
    rows: list[tuple] = [
        ("source", "name", src.name, "", ""), ("source", "frequency", src.frequency, "", "Hz"),
        ("source", "amplitude", src.amplitude, "", "1"),
        ("source", "inclination", np.rad2deg(src.inclination), "", "deg"),
        ("source", "polarization", np.rad2deg(src.polarization), "", "deg"),
        ("source", "longitude", np.rad2deg(src.longitude), "", "deg"),
        ("source", "latitude", np.rad2deg(src.latitude), "", "deg"),
        ("estimate", "variant", cmp.variant, "", ""),
    ]
    rows += [("leakage", c, v, "", "1") for c, v in cmp.leakage.items()]
    rows += [("null_snr", c, v, "", "1") for c, v in cmp.null_snr.items()]
    rows += [("shift", p, s, "", "sigma") for p, s in zip(cmp.params, cmp.shift)]
    worst = float(np.abs(cmp.shift).max())
    rows += [("shift", "max_abs", worst, "", "sigma"),
             ("x", "signal_amplitude", cmp.x_amplitude, "", "m")]
    for when, (est, sigma, rho) in (("before", cmp.before), ("after", cmp.after)):
        rows += [("x", f"amplitude_{when}", est * cmp.x_amplitude, sigma * cmp.x_amplitude, "m"),
                 ("x", f"amplitude_ratio_{when}", est, sigma, "1"), ("x", f"snr_{when}", rho, "", "1")]
    rows += [("x", "retention_after", cmp.retention, "", "1"), ("x", "signal_loss_after", 1.0 - cmp.retention, "", "1"),
             ("check", f"shift_below_{SHIFT_BOUND_SIGMA:g}_sigma", str(worst < SHIFT_BOUND_SIGMA).lower(), "", ""),
             ("check", f"retention_within_{100 * AMPLITUDE_BOUND:g}_percent",
              str(abs(cmp.retention - 1.0) < AMPLITUDE_BOUND).lower(), "", "")]
    return [dict(zip(COLUMNS, (k, i, _fmt(v), _fmt(s), u))) for k, i, v, s, u in rows]


def _fmt(value: Any) -> str:
    if isinstance(value, (float, np.floating)):
        return f"{float(value):.6g}"
    return str(value)


def gw_csv(cmp: GwComparison) -> str:
    """``results/gw.csv`` as text."""
    buf = _io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(gw_rows(cmp))
    return buf.getvalue()


def null_channels(channels: Sequence[str]) -> list[str]:
    """The channels of a TDI product that are not X, Y, Z."""
    return [c for c in channels if c not in MICHELSON]
