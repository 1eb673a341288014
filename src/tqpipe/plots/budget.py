"""Noise-budget figure: ASD of X (and a null channel) per noise source, beside the analytic
constant-delay transfer of each source and the requirement."""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402

from .common import DOUBLE_WIDTH, save_figure

logger = logging.getLogger(__name__)

#: human-readable case names (figure legend)
CASE_LABELS: dict[str, str] = {
    "laser": "laser (true delays)",
    "laser_bias": "laser (ranging bias)",
    "clock_uncorrected": "clock, uncorrected",
    "clock_corrected": "clock, corrected",
    "modulation": "modulation (corrected)",
    "readout": "readout (carrier)",
    "readout_sideband": "readout (sideband, corrected)",
    "optical": "optical",
    "testmass": "test mass",
    "backlink": "backlink",
    "ttl": "TTL",
    "total": "total",
}

#: colour of each case (the analytic curve takes the same colour, dashed)
COLOURS = {
    "laser": "tab:blue", "laser_bias": "tab:cyan", "clock_uncorrected": "tab:red",
    "clock_corrected": "tab:pink", "modulation": "tab:purple", "readout": "tab:green", "readout_sideband": "limegreen",
    "optical": "tab:olive", "testmass": "tab:brown", "backlink": "tab:orange", "ttl": "tab:gray",
    "total": "black",
}


def plot_noise_budget(budget: xr.Dataset, path: str | os.PathLike, dpi: int = 150,
                      channels: Sequence[str] | None = None, title: str | None = None):
    """Figure from :func:`tqpipe.study.budget.noise_budget` output: one log-log panel per channel
    (default: all channels of ``budget``, X first), pm/Hz^1/2; simulated solid, analytic
    constant-delay transfer dashed in the same colour, requirement thick black dotted."""
    chans = list(channels) if channels is not None else [str(c) for c in budget["channel"].values]
    f = budget["frequency"].values
    fig, axes = plt.subplots(1, len(chans), figsize=(DOUBLE_WIDTH, 3.6), sharey=True, squeeze=False)
    axes = axes[0]
    handles = {}
    for ax, ch in zip(axes, chans):
        for case in [str(c) for c in budget["case"].values]:
            sim = budget["asd"].sel(case=case, channel=ch).values
            if not np.isfinite(sim).any():
                continue
            colour = COLOURS.get(case, None)
            lw = 1.6 if case == "total" else 1.0
            (h,) = ax.loglog(f, sim * 1e12, color=colour, lw=lw)
            handles.setdefault(CASE_LABELS.get(case, case), h)
            an = budget["analytic_asd"].sel(case=case, channel=ch).values
            if np.isfinite(an).any():
                ax.loglog(f, an * 1e12, color=colour, lw=0.9, ls="--")
        (h,) = ax.loglog(f, budget["requirement_asd"].sel(channel=ch).values * 1e12, color="k", lw=2.0, ls=":")
        handles.setdefault("requirement (0.3 pm NSF per link)", h)
        ax.set_title(f"{ch}  (solid: simulated, dashed: analytic)", fontsize=8)
        ax.set_xlabel("frequency [Hz]")
        ax.set_xlim(f[0], f[-1])
    axes[0].set_ylabel(r"ASD [pm/Hz$^{1/2}$]")
    lo = np.nanmin(budget["asd"].values[budget["asd"].values > 0]) * 1e12
    hi = np.nanmax(budget["asd"].values) * 1e12
    axes[0].set_ylim(max(lo / 2, 1e-8), hi * 3)
    fig.legend(list(handles.values()), list(handles.keys()), loc="lower center", ncol=4,
               bbox_to_anchor=(0.5, -0.02), frameon=False)
    disabled = str(budget.attrs.get("disabled_cases", ""))
    fig.suptitle(title or f"Noise budget ({budget.attrs.get('duration', 0) / 3600:.3g} h simulated, "
                 f"seed {budget.attrs.get('seed', '?')})"
                 + (f" — disabled in config: {disabled.replace(',', ', ')}" if disabled else ""), fontsize=9)
    fig.tight_layout(rect=(0, 0.14, 1, 1))
    return save_figure(fig, path, dpi=dpi)
