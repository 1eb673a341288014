"""The report stage: which figures the report draws, and the summary, feasibility table, claims and figures it writes."""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

from .. import io
from . import PathLike, read_estimate

logger = logging.getLogger(__name__)


#: composite residual figures: name -> list of (mode, modulation, channel, band) panels
RESIDUAL_FIGURES = {
    "residual_symmetric_C3_12_hf": [("symmetric", "off", "C3_12", "hf")],                      # fig:doubleRes
    "residual_single_hf_vs_lf": [("single", "off", "C3_12", "hf"), ("single", "off", "C3_12", "lf")],  # fig:singleRes
    "residual_C3_12_vs_C3_14": [("symmetric", "off", "C3_12", "hf"), ("symmetric", "off", "C3_14", "hf")],  # fig:C312C314
    "residual_modulation": [("symmetric", "on", "C3_12", "hf")],                              # fig:Result_modulation
    "residual_16_link": [("symmetric", "off", "C3_14", "hf"), ("symmetric", "off", "C28_16", "hf")],
}


def comparison_stems(comparisons: Mapping[str, Mapping[str, Any]]) -> dict[str, list[str]]:
    """``figures.channel_comparisons`` -> figure name -> estimate stems, in the listed order."""
    return {name: [f"{c['variant']}_{ch}_{c['band']}" for ch in c["channels"]] for name, c in comparisons.items()}


#: panels of the estimator comparison (drawn when several estimators are configured)
ESTIMATOR_FIGURE_PANELS = ("single_off_C3_12_hf", "symmetric_off_C3_14_hf", "symmetric_on_C3_12_hf")


def residual_figures(available: list[str], comparisons: Mapping[str, Mapping[str, Any]] | None = None,
                     estimators: list[str] | None = None) -> dict[str, list[str]]:
    """The figures of the report job: composite figures whose panels are all among the
    ``available`` estimate stems, the configured channel comparisons, the estimator comparison,
    the condition numbers and the feasibility and allocation maps. The figures of one estimate
    each are :func:`estimate_figures`."""
    have = set(available)
    out = {}
    panels = [s for s in ESTIMATOR_FIGURE_PANELS if s in have] or sorted(s for s in have if "dwsbias" not in s)[:1]
    if estimators and len(estimators) > 1 and panels:
        out["estimator_comparison"] = panels
    for name, panels in RESIDUAL_FIGURES.items():
        stems = ["_".join(p) for p in panels]
        if all(s in have for s in stems):
            out[name] = stems
    for name, stems in comparison_stems(comparisons or {}).items():
        if all(s in have for s in stems):
            out[name] = stems
    if available:
        out["condition_numbers"] = sorted(available)
        if estimators and "fd" in estimators:  # fd's Fisher matrix is the bound
            out["feasibility_map"] = sorted(available)  # bound against achieved residual (dws-bias checks left out)
            out["allocation_map"] = sorted(available)   # the DWS allocation the bound allows
    return out


def estimate_figures(available: list[str]) -> dict[str, list[str]]:
    """The figures of one estimate each, ``residual_{stem}`` and ``coefficients_{stem}``: drawn
    by one job per variant (:func:`run_estimate_figures`) as its estimates are done, beside the
    other estimates, not in the report job at the end of the DAG."""
    return {f"{kind}_{stem}": [stem] for stem in available for kind in ("residual", "coefficients")}


def allocation_reference(params: Mapping[str, Any]) -> tuple[Any, list[float]]:
    """The simulated DWS noise, magnification and coefficient magnitude the allocation is
    relative to (None when one of them is 0: nothing to scale), and its days, from the report's
    ``params["allocation"]``."""
    from ..study.allocation import Reference

    a = params["allocation"]
    values = (float(a["dws_asd"]), float(a["magnification"]), float(a["magnitude"]))
    if min(values) <= 0:
        logger.info("no DWS allocation: closed_loop.dws.asd, magnification or ttl.magnitude is 0")
        return None, list(a["days"])
    return Reference(*values), list(a["days"])


def run_report(params: Mapping[str, Any], estimates: Mapping[str, PathLike], tables: Mapping[str, PathLike],
               figures: Mapping[str, PathLike], dpi: int = 150, appendices: tuple[PathLike, ...] = ()) -> None:
    """Summary table, feasibility table, claims and the figures of :func:`residual_figures` from
    the estimate products (keyed by stem); ``tables`` names the ``summary``, ``feasibility`` and
    ``claims`` paths, and optionally ``allocation`` (``params["allocation"]`` then gives the
    reference parameters and days, :func:`allocation_reference`); ``appendices``
    (sensitivity.md, monte_carlo.md) are appended to the claims in order."""
    from ..study.feasibility import feasibility_csv
    from ..study.keys import Key
    from ..study.summary import claims_markdown, summary_csv

    data = {stem: read_estimate(path) for stem, path in estimates.items()}
    keyed = {Key.parse(stem, list(params["channels"]), list(params["bands"])): ds for stem, ds in data.items()}
    io.write_text(tables["summary"], summary_csv(keyed))
    io.write_text(tables["feasibility"], feasibility_csv(keyed))
    reference = None
    if "allocation" in tables or "allocation_map" in figures:
        from ..study import allocation

        reference = allocation_reference(params)
        if "allocation" in tables:
            io.write_text(tables["allocation"], allocation.allocation_csv(keyed, *reference))
    text = claims_markdown(keyed, params["duration"], params["fs"], params.get("requirement_convention", "both"))
    for extra in appendices:
        with open(extra, encoding="utf-8") as fh:
            text += "\n" + fh.read()
    from ..provenance import markdown_footer

    io.write_text(tables["claims"], text + markdown_footer())
    layout = residual_figures(list(data), params.get("channel_comparisons", {}), params.get("estimators"))
    draw_figures(params, data, {name: (layout[name], path) for name, path in figures.items()}, dpi, reference)


def run_estimate_figures(params: Mapping[str, Any], estimates: Mapping[str, PathLike],
                         figures: Mapping[str, PathLike], dpi: int = 150) -> None:
    """The figures of :func:`estimate_figures` (named in ``figures``) from the estimate products
    (keyed by stem) they are of."""
    data = {stem: read_estimate(path) for stem, path in estimates.items()}
    layout = estimate_figures(list(data))
    unknown = sorted(set(figures) - set(layout))
    if unknown:
        raise ValueError(f"figures {unknown} are not figures of the estimates given ({sorted(data)})")
    draw_figures(params, data, {name: (layout[name], path) for name, path in figures.items()}, dpi)


def draw_figures(params: Mapping[str, Any], data: Mapping[str, Any],
                 figures: Mapping[str, tuple[list[str], PathLike]], dpi: int,
                 allocation_ref: tuple[Any, list[float]] | None = None) -> None:
    """Draw each figure (name -> (its estimate stems, path)) from the products ``data`` (stem ->
    Dataset); ``allocation_ref`` is :func:`allocation_reference`'s, for the allocation map."""
    from ..plots.feasibility import plot_feasibility
    from ..plots.residuals import (describe, plot_channel_comparison, plot_coefficients, plot_condition_numbers,
                                   plot_residuals)
    from ..study.feasibility import feasibility_rows
    from ..study.keys import Key

    comparisons = params.get("channel_comparisons", {})
    for name, (stems, path) in figures.items():
        keys = [Key.parse(s, list(params["channels"]), list(params["bands"])) for s in stems]
        titles = [describe(data[s], k.mode, k.modulation) for s, k in zip(stems, keys)]
        logger.info("figure %s", name)
        if name == "allocation_map":
            from ..plots.allocation import plot_allocation
            from ..study import allocation

            ref, days = allocation_ref
            curves = {} if ref is None else allocation.allocation_curves({k: data[s] for s, k in zip(stems, keys)}, ref)
            plot_allocation(allocation.DAYS_GRID, curves, None if ref is None else
                            (ref.dws_asd, ref.magnification, ref.magnitude), days, path, dpi=dpi)
        elif name == "feasibility_map":
            plot_feasibility(feasibility_rows({k: data[s] for s, k in zip(stems, keys)}), path, dpi=dpi)
        elif name == "estimator_comparison":
            from ..study.sensitivity import plot_estimator_comparison

            plot_estimator_comparison({t: data[s] for s, t in zip(stems, titles)}, path, dpi=dpi)
        elif name in comparisons:
            k = keys[0]
            plot_channel_comparison([data[s] for s in stems], [key.channel for key in keys],
                                    f"{k.mode} mode, modulation {k.modulation}, band {k.band}", path, dpi=dpi)
        elif name == "condition_numbers":
            plot_condition_numbers(stems, [float(data[s].attrs["condition_number_max"]) for s in stems], path, dpi=dpi)
        elif name.startswith("coefficients_"):
            plot_coefficients(data[stems[0]], titles[0], path, dpi=dpi)
        else:
            plot_residuals([data[s] for s in stems], titles, path, dpi=dpi)
