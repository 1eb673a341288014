"""Shared figure helpers: paper-size figures and deterministic PNG output."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib.pyplot as plt

from ..io import atomic_target
from ..provenance import provenance_line

#: single-column width of a two-column journal page (inches)
COLUMN_WIDTH = 3.4
DOUBLE_WIDTH = 7.0

plt.rcParams.update({
    "font.size": 8,
    "axes.labelsize": 8,
    "legend.fontsize": 7,
    "xtick.labelsize": 7,
    "ytick.labelsize": 7,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "lines.linewidth": 1.0,
})


def save_figure(fig, path: str | os.PathLike, dpi: int = 150) -> Path:
    """Save ``fig`` atomically as PNG without timestamps in the metadata, then close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = atomic_target(path)
    try:
        # no Software/time stamp (bit-identical files); the source hash is provenance
        fig.savefig(tmp, format="png", dpi=dpi, metadata={"Software": None, "Source": provenance_line()},
                    bbox_inches="tight")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    finally:
        plt.close(fig)
    return path


#: line style of each requirement convention in every figure
REQUIREMENT_STYLES = {"flat": ("k-", "requirement: flat 0.3 pm in {ch}"),
                      "per_link_nsf": ("k--", "requirement: 0.3 pm·NSF per link through {ch}")}


def requirement_lines(ax, ds, channel: str = "X", scale: float = 1e12, lw: float = 1.0) -> None:
    """Draw the requirement curve(s) of ``channel`` that ``requirement_convention`` (an attribute
    of the estimate product, ``both`` when absent) names: the curves the claims use."""
    convention = str(ds.attrs.get("requirement_convention", "both"))
    names = ("per_link_nsf", "flat") if convention == "both" else (convention,)
    f = ds["frequency"].values
    for name in names:
        var = ds["requirement_flat_asd" if name == "flat" else "requirement_asd"]
        values = var.sel(channel=channel).values if "channel" in var.dims else var.values
        style, label = REQUIREMENT_STYLES[name]
        ax.loglog(f, values * scale, style, lw=lw, label=label.format(ch=channel))
