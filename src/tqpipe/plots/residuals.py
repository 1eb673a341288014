"""Residual figures of the TTL subtraction (fig:doubleRes, fig:singleRes, fig:C312C314,
fig:Result_modulation and the 16-link comparison)."""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import xarray as xr

from .common import DOUBLE_WIDTH, requirement_lines, save_figure

logger = logging.getLogger(__name__)

PM = 1e12
COLOURS = {"X": "tab:blue", "Y": "tab:orange", "Z": "tab:green"}


def _panel(ax, ds: xr.Dataset, title: str) -> None:
    f = ds["frequency"].values
    for ch in ds["channel"].values:
        c = COLOURS.get(str(ch), None)
        ax.loglog(f, ds["ttl_asd"].sel(channel=ch).values * PM, color=c, alpha=0.35, lw=0.8,
                  label=f"TTL in {ch} (before)")
        ax.loglog(f, ds["residual_asd"].sel(channel=ch).values * PM, color=c, lw=1.3,
                  label=f"TTL residual in {ch}")
        if "residual_asd_wiener" in ds:  # the optimal subtraction beside the paper's direct one
            ax.loglog(f, ds["residual_asd_wiener"].sel(channel=ch).values * PM, color=c, lw=1.0, ls="--",
                      label=f"TTL residual in {ch}, Wiener")
    _shade_raises(ax, ds)
    requirement_lines(ax, ds, "X", PM)
    flat, per_link = float(ds.attrs["max_residual_ratio_flat"]), float(ds.attrs["max_residual_ratio"])
    flag = "" if int(ds.attrs["fit_ok"]) else f"; fit self-checks failed: {ds.attrs['failed_checks']}"
    ax.set_title(f"{title}\nmax residual over X, Y, Z / flat 0.3 pm = {flat:.2g} "
                 f"({'below' if flat < 1 else 'above'}); / 0.3 pm·NSF per link = {per_link:.2g} "
                 f"({'below' if per_link < 1 else 'above'}){flag}", fontsize=8)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("ASD [pm/Hz$^{1/2}$]")


def _shade_raises(ax, ds: xr.Dataset) -> None:
    """Shade the log bins where the subtraction raises X, Y or Z beyond the ASD scatter
    (``subtraction_raises``; products without it are drawn unshaded)."""
    if "subtraction_raises" not in ds:
        return
    flags = ds["subtraction_raises"].values.astype(bool)
    f = ds["frequency"].values
    if not flags.any() or f.size < 2:
        return
    mid = np.sqrt(f[1:] * f[:-1])
    edges = np.concatenate([[f[0] ** 2 / mid[0]], mid, [f[-1] ** 2 / mid[-1]]])
    chans = [str(c) for c in ds["channel"].values]
    label = (f"subtraction raises {'/'.join(c for c, row in zip(chans, flags) if row.any())} "
             f"(worst channel {100 * float(ds.attrs.get('check_subtraction_harm', np.nan)):.0f} % of the band)")
    for k in np.flatnonzero(flags.any(axis=0)):
        ax.axvspan(edges[k], edges[k + 1], color="tab:red", alpha=0.12, lw=0, label=label)
        label = None


def plot_residuals(datasets: Sequence[xr.Dataset], titles: Sequence[str], path: str | os.PathLike,
                   dpi: int = 150):
    """One panel per estimate: TTL before, TTL residual in X, Y, Z, and the requirement."""
    if not datasets or len(datasets) != len(titles):
        raise ValueError("plot_residuals needs one title per dataset (at least one)")
    n = len(datasets)
    fig, axes = plt.subplots(n, 1, figsize=(DOUBLE_WIDTH * 0.75, 3.0 * n), squeeze=False)
    for ax, ds, title in zip(axes[:, 0], datasets, titles):
        _panel(ax, ds, title)
    axes[0, 0].legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)  # off the curves
    fig.tight_layout()
    return save_figure(fig, path, dpi=dpi)


def channel_label(name: str, attrs: Mapping[str, Any] | None = None) -> str:
    """Legend label of a channel family: a search-found channel (``S16a``) with its path string
    (``channel_paths`` attribute of the estimate product), others by name."""
    paths = (attrs or {}).get("channel_paths")
    return f"{name} [{paths}]" if paths else name


def plot_channel_comparison(datasets: Sequence[xr.Dataset], names: Sequence[str], title: str,
                            path: str | os.PathLike, dpi: int = 150):
    """TTL residual in X, Y, Z (one panel each) of estimates from several channels, overlaid;
    the first channel is the reference (drawn black). Legend: max residual / flat 0.3 pm in X, Y, Z."""
    if len(datasets) < 2 or len(datasets) != len(names):
        raise ValueError("plot_channel_comparison needs one name per dataset (at least two)")
    fig, axes = plt.subplots(1, 3, figsize=(DOUBLE_WIDTH, 3.2 + 0.18 * len(names)), sharey=True)
    colours = plt.get_cmap("tab10")
    for ax, ch in zip(axes, ("X", "Y", "Z")):
        for k, (ds, name) in enumerate(zip(datasets, names)):
            ratios = "/".join(f"{float(ds['residual_ratio_flat'].sel(channel=c).max()):.2g}" for c in ("X", "Y", "Z"))
            ax.loglog(ds["frequency"].values, ds["residual_asd"].sel(channel=ch).values * PM,
                      color="k" if k == 0 else colours(k - 1), lw=1.6 if k == 0 else 1.0,
                      label=f"{channel_label(name, ds.attrs)}  (max residual / 0.3 pm in X/Y/Z: {ratios})")
        requirement_lines(ax, datasets[0], ch, PM, lw=0.8)
        ax.set_title(f"TTL residual in {ch}", fontsize=8)
        ax.set_xlabel("frequency [Hz]")
    axes[0].set_ylabel("ASD [pm/Hz$^{1/2}$]")
    handles, labels_ = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels_, loc="lower center", ncol=1, frameon=False)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout(rect=(0, 0.07 * (len(names) + 1) / 2 + 0.04, 1, 1))
    return save_figure(fig, path, dpi=dpi)


def describe(ds: xr.Dataset, mode: str, modulation: str) -> str:
    """Panel title of an estimate product."""
    band = ds.attrs["band"]
    lo, hi = ds.attrs["band_low"], ds.attrs["band_high"]
    bias = float(ds.attrs.get("dws_bias", 0.0))
    extra = f", DWS bias {bias:g} rad" if bias else ""
    return (f"{mode} mode, modulation {modulation}, {ds.attrs['channel_family']} "
            f"({band}: {lo:g}–{hi:g} Hz){extra}")


def plot_coefficients(ds: xr.Dataset, title: str, path: str | os.PathLike, dpi: int = 150):
    """Estimated vs true TTL coefficients with σ (estimator) and Fisher σ (bound)."""
    names = [str(p) for p in ds["param"].values]
    fig, axes = plt.subplots(2, 1, figsize=(DOUBLE_WIDTH, 5.0))
    for ax, term, scale, unit in ((axes[0], "constant", 1e3, "mm/rad"), (axes[1], "drift", 1e3 * 86400, "mm/rad/day")):
        idx = [k for k, n in enumerate(names) if n.endswith(term)]
        x = np.arange(len(idx))
        ax.plot(x, ds["truth"].values[idx] * scale, "k_", ms=10, mew=2, label="truth")
        ax.errorbar(x - 0.15, ds["estimate"].values[idx] * scale, yerr=ds["sigma"].values[idx] * scale,
                    fmt="o", ms=3, color="tab:blue", label="estimate ± σ")
        ax.errorbar(x + 0.15, ds["estimate"].values[idx] * scale, yerr=ds["fisher_sigma"].values[idx] * scale,
                    fmt="none", color="tab:red", capsize=2, label="± Fisher σ")
        ax.set_xticks(x)
        ax.set_xticklabels([names[k].rsplit("_", 1)[0] for k in idx], rotation=90)
        ax.set_ylabel(f"{term} [{unit}]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(ncol=3)
    axes[0].set_title(f"{title}\ncondition number {float(ds.attrs['condition_number_max']):.3g}", fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path, dpi=dpi)


def plot_condition_numbers(labels_: Sequence[str], values: Sequence[float], path: str | os.PathLike,
                           dpi: int = 150):
    """Condition number of the scaled design matrix per estimation variant."""
    longest = max((len(s) for s in labels_), default=0)
    fig, ax = plt.subplots(figsize=(DOUBLE_WIDTH, 2.4 + 0.055 * longest))  # room for rotated path-string names
    ax.bar(np.arange(len(values)), values, color="tab:blue")
    ax.set_yscale("log")
    ax.set_xticks(np.arange(len(values)))
    ax.set_xticklabels(labels_, rotation=90)
    ax.set_ylabel("condition number")
    ax.set_title("scaled design matrix of the least-squares fit, per variant", fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path, dpi=dpi)
