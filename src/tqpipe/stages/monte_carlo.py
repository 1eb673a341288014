"""Monte Carlo aggregation stage: the estimates of every seed in, monte_carlo.{csv,md}, the pulls and figures out.

The per-seed products come from the ordinary stages run with each seed's config
(:func:`tqpipe.study.monte_carlo.seed_config`); this module only gathers them. No Snakemake here.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from typing import Any

from .. import io
from . import PathLike, read_estimate

logger = logging.getLogger(__name__)


def seed_rule(config: Mapping[str, Any]) -> str:
    """How the run's seeds were chosen, in words (for monte_carlo.md)."""
    spec = config["monte_carlo"]["seeds"]
    if isinstance(spec, int):
        return f"root seed {config['seed']} + 1..{spec}"
    return "listed in monte_carlo.seeds"


def monte_carlo_params(config: Mapping[str, Any]) -> dict:
    """What the aggregation needs: the seeds, how they were chosen, the names to parse."""
    from ..study.monte_carlo import seeds

    check = config["variants"]["dws_bias_check"]
    channels = sorted(set(config["variants"]["channels"]) | ({check["channel"]} if check["enabled"] else set()))
    return {"seeds": seeds(config), "rule": seed_rule(config), "duration": config["duration"], "fs": config["fs"],
            "channels": channels, "bands": sorted(config["estimation"]["bands"]),
            "requirement_convention": config["requirement"]["convention"]}


def run_monte_carlo(params: Mapping[str, Any], entries: Sequence[Sequence], paths: Sequence[PathLike],
                    outputs: Mapping[str, PathLike], figures: Mapping[str, PathLike], dpi: int = 150) -> None:
    """``outputs`` ``csv`` (monte_carlo.csv), ``pulls`` (monte_carlo_pulls.csv) and ``md``
    (monte_carlo.md) and the residual band figures (``monte_carlo_residual_{stem}`` -> path)
    from the estimates of every seed (``entries``: (seed, stem) pairs in the order of ``paths``)."""
    from ..study import monte_carlo as mc
    from ..plots.monte_carlo import plot_residual_band
    from ..plots.residuals import describe
    from ..study.keys import Key

    entries = [(int(seed), str(stem)) for seed, stem in entries]
    if len(entries) != len(paths):
        raise ValueError(f"run_monte_carlo: {len(entries)} entries for {len(paths)} estimate files")
    missing = sorted(set(params["seeds"]) - {seed for seed, _ in entries})
    if missing:
        raise ValueError(f"run_monte_carlo: no estimates for seed(s) {missing}")
    per_seed: dict[int, dict] = {}
    by_stem: dict[str, list] = {}
    for (seed, stem), path in zip(entries, paths):
        ds = read_estimate(path)
        per_seed.setdefault(seed, {})[Key.parse(stem, params["channels"], params["bands"])] = ds
        by_stem.setdefault(stem, []).append(ds)
    io.write_text(outputs["csv"], mc.monte_carlo_csv(per_seed))
    io.write_text(outputs["pulls"], mc.pulls_csv(per_seed))
    io.write_text(outputs["md"], mc.monte_carlo_markdown(per_seed, params["duration"], params["rule"]))
    prefix = "monte_carlo_residual_"
    for name, path in figures.items():
        stem = name[len(prefix):] if name.startswith(prefix) else None
        if stem not in by_stem:
            raise ValueError(f"run_monte_carlo: figure {name!r} names no estimate of the Monte Carlo")
        key = Key.parse(stem, params["channels"], params["bands"])
        title = f"Monte Carlo: {describe(by_stem[stem][0], key.mode, key.modulation)}"
        plot_residual_band(mc.residual_band(by_stem[stem]), title, path, dpi=dpi)
    logger.info("Monte Carlo: %d seeds, %d estimates, %d figures", len(per_seed), len(entries), len(figures))
