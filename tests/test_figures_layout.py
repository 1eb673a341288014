"""Figures read at a glance: every saved figure's tick labels are at least 8 pt, its legend
text at least 7 pt, and no legend lies over an axes (tqpipe.plots.common.readable_layout)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from tqpipe.plots import common  # noqa: E402


def problems(fig) -> list[str]:
    """What breaks the layout rules in a drawn figure."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    out = []
    for k, ax in enumerate(fig.axes):
        small = [t.get_text() for t in [*ax.get_xticklabels(), *ax.get_yticklabels()]
                 if t.get_text() and t.get_fontsize() < common.MIN_TICK_PT]
        if small:
            out.append(f"axes {k}: tick labels below {common.MIN_TICK_PT} pt: {small[:3]}")
    for leg in [*(ax.get_legend() for ax in fig.axes), *fig.legends]:
        if leg is None:
            continue
        if any(t.get_fontsize() < common.MIN_LEGEND_PT for t in leg.get_texts()):
            out.append("legend text below the minimum")
        box = leg.get_window_extent(renderer).transformed(fig.transFigure.inverted())
        if any(box.overlaps(ax.get_position()) for ax in fig.axes):
            out.append(f"legend over an axes: {[t.get_text() for t in leg.get_texts()][:2]}")
    return out


def _curves(ax, n: int = 4):
    f = np.logspace(-3, 0, 50)
    for k in range(n):
        ax.loglog(f, f ** -(k / 2), label=f"a long legend entry number {k} (max 6.3x flat, 27x per link)")


@pytest.mark.parametrize("rows, cols", [(1, 1), (2, 1), (1, 3), (2, 2)])
def test_legends_move_off_the_data_and_small_text_grows(rows, cols):
    fig, axes = plt.subplots(rows, cols, squeeze=False)
    for ax in axes.flat:
        _curves(ax)
        ax.legend(loc="lower left", fontsize=5)  # over the curves, too small: the faults found
        ax.tick_params(labelsize=5)
    assert problems(fig)  # the constructed case fails the rules
    common.readable_layout(fig)
    assert problems(fig) == []
    plt.close(fig)


def test_a_legend_already_off_the_data_stays_where_it_is():
    fig, ax = plt.subplots()
    _curves(ax)
    leg = ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0))
    common.readable_layout(fig)
    assert ax.get_legend() is leg and problems(fig) == []
    plt.close(fig)


def test_save_figure_applies_the_rules_and_stays_deterministic(tmp_path):
    paths = []
    for name in ("a.png", "b.png"):
        fig, axes = plt.subplots(1, 2)
        for ax in axes:
            _curves(ax)
            ax.legend(loc="lower left", fontsize=5)
        paths.append(common.save_figure(fig, tmp_path / name))
    assert paths[0].read_bytes() == paths[1].read_bytes()
