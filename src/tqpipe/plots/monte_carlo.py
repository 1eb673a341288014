"""Monte Carlo residual figure: the TTL residual ASD's median over seeds and its 5–95 % band."""

from __future__ import annotations

import logging
import os

import matplotlib.pyplot as plt
import xarray as xr

from .common import DOUBLE_WIDTH, requirement_lines, save_figure
from .residuals import COLOURS, PM

logger = logging.getLogger(__name__)


def plot_residual_band(band: xr.Dataset, title: str, path: str | os.PathLike, dpi: int = 150):
    """One panel per channel (X, Y, Z): TTL before and the residual, median over seeds with the
    5–95 % band shaded, and both requirement curves. ``band`` is
    :func:`tqpipe.study.monte_carlo.residual_band`."""
    channels = [str(c) for c in band["channel"].values]
    f = band["frequency"].values
    fig, axes = plt.subplots(1, len(channels), figsize=(DOUBLE_WIDTH, 3.4), sharey=True, squeeze=False)
    for ax, ch in zip(axes[0], channels):
        colour = COLOURS.get(ch)
        sel = {"channel": ch}
        ax.fill_between(f, band["ttl_asd_low"].sel(sel).values * PM, band["ttl_asd_high"].sel(sel).values * PM,
                        color=colour, alpha=0.12, lw=0)
        ax.loglog(f, band["ttl_asd_median"].sel(sel).values * PM, color=colour, alpha=0.45, lw=0.8,
                  label="TTL before (median)")
        ax.fill_between(f, band["residual_asd_low"].sel(sel).values * PM,
                        band["residual_asd_high"].sel(sel).values * PM, color=colour, alpha=0.3, lw=0,
                        label="residual 5–95 %")
        ax.loglog(f, band["residual_asd_median"].sel(sel).values * PM, color=colour, lw=1.3,
                  label="residual (median)")
        requirement_lines(ax, band, ch, PM, lw=0.9)
        ax.set_title(f"TTL residual in {ch}", fontsize=8)
        ax.set_xlabel("frequency [Hz]")
    axes[0, 0].set_ylabel("ASD [pm/Hz$^{1/2}$]")
    axes[0, 0].legend(loc="lower left")
    a = band.attrs
    fig.suptitle(f"{title}\n{int(a['seeds'])} seeds; max residual / flat 0.3 pm: median {a['ratio_flat_median']:.3g} "
                 f"(5–95 %: {a['ratio_flat_low']:.3g}–{a['ratio_flat_high']:.3g})", fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path, dpi=dpi)
