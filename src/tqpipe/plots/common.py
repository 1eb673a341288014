"""Shared figure helpers: paper-size figures, a layout read at a glance, deterministic PNG output.

Every figure passes :func:`readable_layout` on saving: tick labels of at least
:data:`MIN_TICK_PT` and legend text of at least :data:`MIN_LEGEND_PT`, and no legend over data.
A legend that overlaps an axes moves to the right of its own axes when nothing is there, else
below the figure (stacked in the order of the axes); the PNG grows to hold it.
"""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib.pyplot as plt
from matplotlib.transforms import Bbox

from ..io import atomic_target
from ..provenance import provenance_line

#: single-column width of a two-column journal page (inches)
COLUMN_WIDTH = 3.4
DOUBLE_WIDTH = 7.0

plt.rcParams.update({
    "font.size": 8,
    "axes.labelsize": 8,
    "legend.fontsize": 7,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "lines.linewidth": 1.0,
})


#: smallest tick label and legend text (pt) a figure may carry
MIN_TICK_PT = 8.0
MIN_LEGEND_PT = 7.0


def _extent(artist, renderer, fig) -> Bbox:
    """An artist's (or a display-space Bbox's) extent in figure coordinates."""
    box = artist if isinstance(artist, Bbox) else artist.get_window_extent(renderer)
    return box.transformed(fig.transFigure.inverted())


def _covers_an_axes(legend, fig, renderer) -> bool:
    box = _extent(legend, renderer, fig)
    return any(box.overlaps(ax.get_position()) for ax in fig.axes if ax.get_visible() and ax.axison)


def _free_right_of(ax, fig) -> bool:
    """No other visible axes to the right of ``ax`` at its height."""
    pos = ax.get_position()
    return not any(o is not ax and o.axison and o.get_position().x0 >= pos.x1 - 1e-9
                   and o.get_position().y0 < pos.y1 and o.get_position().y1 > pos.y0 for o in fig.axes)


def readable_layout(fig) -> None:
    """Raise small tick labels and legend text to the minimum, and move legends off the data."""
    for ax in fig.axes:
        for label in [*ax.get_xticklabels(which="both"), *ax.get_yticklabels(which="both")]:
            label.set_fontsize(max(MIN_TICK_PT, label.get_fontsize()))
    legends = [leg for leg in [*(ax.get_legend() for ax in fig.axes), *fig.legends] if leg is not None]
    for leg in legends:
        for text in leg.get_texts():
            text.set_fontsize(max(MIN_LEGEND_PT, text.get_fontsize()))
    if not any(ax.get_legend() is not None for ax in fig.axes):
        return  # nothing to move: save without the extra draw
    fig.canvas.draw()  # extents need a laid-out figure
    renderer = fig.canvas.get_renderer()
    below = []
    for ax in fig.axes:
        leg = ax.get_legend()
        if leg is None or not _covers_an_axes(leg, fig, renderer):
            continue
        handles, texts = leg.legend_handles, [t.get_text() for t in leg.get_texts()]
        leg.remove()
        if _free_right_of(ax, fig):
            ax.legend(handles, texts, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
        else:
            below.append((handles, texts))
    # under the lowest axes with its tick labels and x label
    top = min((_extent(ax.get_tightbbox(renderer), None, fig).y0 for ax in fig.axes if ax.get_visible()),
              default=0.0) - 0.01
    for handles, texts in below:
        leg = fig.legend(handles, texts, loc="upper center", bbox_to_anchor=(0.5, top), ncol=2, frameon=False)
        fig.canvas.draw()
        top = _extent(leg, fig.canvas.get_renderer(), fig).y0


def save_figure(fig, path: str | os.PathLike, dpi: int = 150) -> Path:
    """Save ``fig`` atomically as PNG without timestamps in the metadata, then close it; the
    layout first passes :func:`readable_layout`."""
    readable_layout(fig)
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
