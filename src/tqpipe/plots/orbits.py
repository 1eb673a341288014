"""Figure of the orbit product: arm lengths, vertex angles and light travel times."""

from __future__ import annotations

import os

import matplotlib.pyplot as plt
import numpy as np
import xarray as xr

from .common import DOUBLE_WIDTH, save_figure


def plot_orbits(ds: xr.Dataset, path: str | os.PathLike, dpi: int = 150):
    """Three stacked panels over the simulated span, time in hours."""
    hours = ds["time"].values / 3600.0
    fig, axes = plt.subplots(3, 1, figsize=(DOUBLE_WIDTH, 6.0), sharex=True)
    mean_arm = float(ds["armlength"].mean())
    for link in ds["link"].values:
        axes[0].plot(hours, (ds["armlength"].sel(link=link).values - mean_arm) / 1e3, label=f"L{link}")
        axes[2].plot(hours, ds["ltt"].sel(link=link).values, label=f"d{link}")
    axes[0].set_ylabel(f"arm length − {mean_arm / 1e3:.1f} km [km]")
    for sc in ds["sc"].values:
        axes[1].plot(hours, np.rad2deg(ds["vertex_angle"].sel(sc=sc).values), label=f"SC{sc}")
    axes[1].set_ylabel("vertex angle [deg]")
    axes[2].set_ylabel("light travel time [s]")
    axes[2].set_xlabel("time [h]")
    for ax in axes:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    axes[0].set_title("TianQin constellation: arm lengths, vertex angles, light travel times")
    return save_figure(fig, path, dpi=dpi)
