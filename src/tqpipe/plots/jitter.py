"""Figures of the closed-loop jitter product (paper fig:Jitter_timedomain, fig:Jitter_double,
fig:Jitter_single). Inputs are the Datasets of :func:`tqpipe.physics.closedloop.simulate_jitter`."""

from __future__ import annotations

import os

import matplotlib.pyplot as plt
import numpy as np
import xarray as xr

from .. import labels
from ..spectra import log_asd
from .common import COLUMN_WIDTH, DOUBLE_WIDTH, save_figure

#: pointing-jitter requirement drawn on the ASD figures (rad/Hz^1/2)
REQUIREMENT = 10e-9
NRAD = 1e9

_MODE_TITLE = {"symmetric": "symmetric MOSA actuation", "single": "single MOSA actuation"}


def _fs(ds: xr.Dataset) -> float:
    t = ds["time"].values
    if t.size < 2:
        raise ValueError("jitter dataset needs at least two time samples")
    return float(ds.attrs.get("fs", 1.0 / (t[1] - t[0])))


def _check(ds: xr.Dataset, sc: str) -> None:
    labels.check_sc(sc)
    for var in ("sc_roll", "sc_pitch", "sc_yaw", "mosa_yaw", "dws_eta_measured", "dws_phi_measured"):
        if var not in ds:
            raise ValueError(f"jitter dataset lacks variable {var!r}")


def plot_jitter_timedomain(ds_symmetric: xr.Dataset, ds_single: xr.Dataset, path: str | os.PathLike,
                           sc: str = "1", zoom: float = 600.0, max_points: int = 100_000, dpi: int = 150):
    """fig:Jitter_timedomain — satellite three-axis jitter and both MOSA yaw jitters of
    spacecraft ``sc`` in the time domain; upper row symmetric, lower row single mode; left
    column the whole span (hours), right column the first ``zoom`` seconds.

    Series longer than ``max_points`` are drawn every k-th sample in the left column
    (display only).
    """
    fig, axes = plt.subplots(2, 2, figsize=(DOUBLE_WIDTH, 5.0), sharey=True,
                             gridspec_kw={"width_ratios": [2.2, 1.0]})
    for row, ds, mode in zip(axes, (ds_symmetric, ds_single), ("symmetric", "single")):
        _check(ds, sc)
        left, right = labels.mosas_of(sc)
        t = ds["time"].values
        step = max(1, int(np.ceil(t.size / max_points)))
        nz = int(np.searchsorted(t, t[0] + zoom))
        series = [
            (ds["mosa_yaw"].sel(mosa=left), rf"$\Delta\psi_1$ (MOSA {left})", "C3"),
            (ds["mosa_yaw"].sel(mosa=right), rf"$\Delta\psi_2$ (MOSA {right})", "C4"),
            (ds["sc_roll"].sel(sc=sc), r"$\theta_\mathrm{S}$ (roll)", "C0"),
            (ds["sc_pitch"].sel(sc=sc), r"$\eta_\mathrm{S}$ (pitch)", "C1"),
            (ds["sc_yaw"].sel(sc=sc), r"$\varphi_\mathrm{S}$ (yaw)", "C2"),
        ]
        for da, lab, col in series:
            x = da.values * NRAD
            row[0].plot(t[::step] / 3600.0, x[::step], lw=0.4, color=col, label=lab)
            row[1].plot(t[:nz], x[:nz], lw=0.7, color=col, label=lab)
        row[0].set_ylabel("angle [nrad]")
        row[0].set_title(f"SC{sc}, {_MODE_TITLE[mode]}", fontsize=8)
        row[1].set_title(f"first {zoom:g} s", fontsize=8)
    fig.subplots_adjust(hspace=0.4)
    axes[0, 1].legend(loc="upper left", bbox_to_anchor=(1.03, 1.0), borderaxespad=0.0)
    axes[1, 0].set_xlabel("time [h]")
    axes[1, 1].set_xlabel("time [s]")
    return save_figure(fig, path, dpi=dpi)


def plot_jitter_asd(ds: xr.Dataset, path: str | os.PathLike, sc: str = "1", fmin: float = 1e-4,
                    fmax: float = 1.0, bins_per_decade: int = 20, title: str | None = None,
                    dpi: int = 150):
    """ASD figure of one mode (fig:Jitter_double / fig:Jitter_single).

    Upper panel: satellite roll, pitch, yaw jitter and both MOSA yaw jitters (true angles,
    which generate TTL); lower panel: the two measured DWS readouts (pitch and yaw of both
    MOSAs), with the 10 nrad/Hz^1/2 requirement and the DWS sensing-noise floor.
    """
    _check(ds, sc)
    fs = _fs(ds)
    n = ds.sizes["time"]
    fmin = max(fmin, 4.0 * fs / n)
    left, right = labels.mosas_of(sc)
    fig, axes = plt.subplots(2, 1, figsize=(COLUMN_WIDTH, 5.0), sharex=True)
    upper = [
        (ds["sc_roll"].sel(sc=sc), r"$\theta_\mathrm{S}$"),
        (ds["sc_pitch"].sel(sc=sc), r"$\eta_\mathrm{S}$"),
        (ds["sc_yaw"].sel(sc=sc), r"$\varphi_\mathrm{S}$"),
        (ds["mosa_yaw"].sel(mosa=left), rf"$\Delta\psi_1$ ({left})"),
        (ds["mosa_yaw"].sel(mosa=right), rf"$\Delta\psi_2$ ({right})"),
    ]
    lower = [
        (ds["dws_eta_measured"].sel(mosa=left), rf"$\hat\eta_1^\mathrm{{DWS}}$ ({left})"),
        (ds["dws_phi_measured"].sel(mosa=left), rf"$\hat\varphi_1^\mathrm{{DWS}}$ ({left})"),
        (ds["dws_eta_measured"].sel(mosa=right), rf"$\hat\eta_2^\mathrm{{DWS}}$ ({right})"),
        (ds["dws_phi_measured"].sel(mosa=right), rf"$\hat\varphi_2^\mathrm{{DWS}}$ ({right})"),
    ]
    for ax, group in zip(axes, (upper, lower)):
        for da, lab in group:
            x = np.asarray(da.values, float)
            if not np.any(x):
                ax.plot([], [], label=lab + " (locked, 0)")
                continue
            f, a = log_asd(x, fs, fmin=fmin, fmax=fmax, bins_per_decade=bins_per_decade)
            ax.loglog(f, a * NRAD, label=lab)
        ax.axhline(REQUIREMENT * NRAD, color="k", ls="--", lw=1.0, label="requirement 10 nrad/Hz$^{1/2}$")
        ax.set_ylabel(r"ASD [nrad/Hz$^{1/2}$]")
        ax.set_xlim(fmin, fmax)
        ax.legend(loc="lower left", ncol=2)
    dws_floor = ds.attrs.get("dws_sensing_asd")
    if dws_floor:
        axes[1].axhline(float(dws_floor) * NRAD, color="0.5", ls=":", lw=1.0, label="DWS sensing noise (model)")
        axes[1].legend(loc="lower left", ncol=2)
    axes[1].set_xlabel("frequency [Hz]")
    mode = ds.attrs.get("mode", "")
    axes[0].set_title(title or f"SC{sc}, {_MODE_TITLE.get(mode, mode)}"
                      + (", modulation on" if ds.attrs.get("modulation") == "on" else ""), fontsize=8)
    axes[0].text(0.98, 0.95, "satellite and MOSA jitter", transform=axes[0].transAxes, ha="right",
                 va="top", fontsize=7)
    axes[1].text(0.98, 0.95, "DWS readouts", transform=axes[1].transAxes, ha="right", va="top",
                 fontsize=7)
    return save_figure(fig, path, dpi=dpi)


def plot_jitter_double(ds: xr.Dataset, path: str | os.PathLike, sc: str = "1", dpi: int = 150, **kw):
    """fig:Jitter_double (symmetric mode)."""
    if ds.attrs.get("mode", "symmetric") != "symmetric":
        raise ValueError(f"fig:Jitter_double needs the symmetric-mode dataset, got mode {ds.attrs.get('mode')!r}")
    return plot_jitter_asd(ds, path, sc=sc, dpi=dpi, **kw)


def plot_jitter_single(ds: xr.Dataset, path: str | os.PathLike, sc: str = "1", dpi: int = 150, **kw):
    """fig:Jitter_single (single-MOSA mode)."""
    if ds.attrs.get("mode", "single") != "single":
        raise ValueError(f"fig:Jitter_single needs the single-mode dataset, got mode {ds.attrs.get('mode')!r}")
    return plot_jitter_asd(ds, path, sc=sc, dpi=dpi, **kw)
