"""Figure of the Cramér–Rao map: bound residual against achieved residual per variant, channel and band."""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from .common import DOUBLE_WIDTH, save_figure

log = logging.getLogger(__name__)


def _families(channels: str) -> str:
    """``C3_14_r1+C3_14_r2+C3_14_r3`` -> ``C3_14``: the channel families of a fit's rotations."""
    fams = [c.rsplit("_r", 1)[0] if c.rsplit("_r", 1)[-1].isdigit() else c for c in channels.split("+")]
    return "+".join(dict.fromkeys(fams))


def plot_feasibility(rows: Sequence[Mapping[str, str]], path: str | os.PathLike, dpi: int = 150) -> Path:
    """One column per row of ``results/feasibility.csv``: the bound (its sensing-noise floor
    alone hatched) and the achieved residual, both as max over frequency / flat requirement."""
    if not rows:
        raise ValueError("plot_feasibility: no feasibility rows (no estimate product stores a bound)")
    labels = [f"{r['mode']}/{r['modulation']}\n{_families(r['channels'])}\n{r['band']}" for r in rows]
    bound = np.array([float(r["bound_residual_ratio_flat"]) for r in rows])
    floor = np.array([float(r["floor_ratio_flat"]) for r in rows])
    achieved = np.array([float(r["achieved_residual_ratio_flat"]) for r in rows])
    x = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(DOUBLE_WIDTH, 3.0))
    ax.bar(x - 0.2, bound, 0.4, label="Cramér–Rao bound (estimation error + floor)", color="C0")
    ax.bar(x - 0.2, floor, 0.4, label="floor: sensing noise injected with the true coefficients",
           color="none", edgecolor="k", hatch="//")
    ax.bar(x + 0.2, achieved, 0.4, label="achieved (estimator in the label)", color="C1")
    for xi, r in zip(x, rows):
        ax.annotate(r["achieved_estimator"], (xi + 0.2, achieved[xi]), ha="center", va="bottom", fontsize=7)
    ax.axhline(1.0, color="k", lw=0.8, ls="--", label="requirement (flat 0.3 pm/Hz$^{1/2}$ in X)")
    ax.set_yscale("log")
    ax.set_xticks(x, labels)
    ax.set_ylabel("max residual / requirement in X")
    ax.legend(loc="upper left")
    log.info("feasibility figure: %d rows", len(rows))
    return save_figure(fig, path, dpi=dpi)
