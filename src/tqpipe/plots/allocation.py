"""Figure of the DWS allocation: the sensing noise, magnification and coefficient magnitude that meet each requirement against data length."""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from .common import DOUBLE_WIDTH, save_figure

log = logging.getLogger(__name__)

#: (column of product_allocation, axis label, scale to the plotted unit)
AXES = (("dws_asd_max", "largest DWS sensing noise\nbefore M (nrad/Hz$^{1/2}$)", 1e9),
        ("magnification_min", "smallest magnification M", 1.0),
        ("magnitude_max", "largest |C| (mm/rad)", 1e3))


def plot_allocation(days: np.ndarray, curves: Mapping[str, Mapping[str, Mapping[str, Mapping[str, np.ndarray]]]],
                    reference: tuple[float, float, float] | None, marked_days: list[float],
                    path: str | os.PathLike, dpi: int = 150) -> Path:
    """One row per reading, one column per allocated quantity against data length ``days``:
    ``curves[label][reading][subtraction][column]`` (columns of :data:`AXES`, in SI; 0 or inf
    where no value meets the requirement), direct solid and Wiener dashed, the simulated
    ``reference`` (DWS noise, magnification, magnitude; dotted) and the table's ``marked_days``.
    Without curves (no fd bound, or no reference: a run without DWS noise or TTL) the figure
    says so. The curve has a gap where no value meets the requirement at a length (0) and where
    any value does (inf: the TTL itself below the requirement); ``allocation.csv`` tells them apart."""
    if not curves or reference is None:
        fig, ax = plt.subplots(figsize=(DOUBLE_WIDTH, 1.5))
        ax.axis("off")
        ax.text(0.5, 0.5, "no DWS allocation: " + ("no simulated DWS noise or TTL to scale" if reference is None
                                                    else "no estimate carries an fd bound"), ha="center", va="center")
        return save_figure(fig, path, dpi=dpi)
    readings = list(next(iter(curves.values())))
    fig, axes = plt.subplots(len(readings), len(AXES), figsize=(DOUBLE_WIDTH, 4.6), sharex=True, squeeze=False)
    for i, reading in enumerate(readings):
        for k, (label, per) in enumerate(curves.items()):
            for sub, ls in (("direct", "-"), ("wiener", "--")):
                for j, (col, _, unit) in enumerate(AXES):
                    y = np.asarray(per[reading][sub][col], dtype=float) * unit
                    y[~np.isfinite(y) | (y <= 0)] = np.nan  # unreachable or unlimited: a gap
                    axes[i, j].plot(days, y, ls=ls, color=f"C{k}", label=f"{label}, {sub}" if i == j == 0 else None)
        for j, (_, ylabel, unit) in enumerate(AXES):
            ax = axes[i, j]
            ax.axhline(reference[j] * unit, color="k", ls=":", lw=0.8)
            for d in marked_days:
                ax.axvline(d, color="0.6", lw=0.5)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_title(reading, fontsize=8)
            if i == len(readings) - 1:
                ax.set_xlabel("data length (days)")
            ax.set_ylabel(ylabel, fontsize=7)
    fig.legend(loc="lower center", ncol=2, bbox_to_anchor=(0.5, -0.02))
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    log.info("allocation figure: %d bounds", len(curves))
    return save_figure(fig, path, dpi=dpi)
