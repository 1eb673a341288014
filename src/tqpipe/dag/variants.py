"""The run's variant grid as the DAG sees it: which variants, figures and inputs a config asks for.

Cross-checks the schema cannot express; every error names the key.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..config import ConfigError
from ..estimation import estimators
from ..stages import MODES, MODULATIONS, load_tdi_catalogue

__all__ = ["MODES", "MODULATIONS", "budget_variants", "check_variants", "estimate_reads_noise_only",
           "needs_noise_only", "sweep_variants"]


def check_variants(config: Mapping[str, Any]) -> None:
    """Cross-checks the schema cannot express; errors name the key."""
    bands = config["estimation"]["bands"]
    for k, name in enumerate(config["variants"]["bands"]):
        if name not in bands:
            raise ConfigError(f"invalid config key variants.bands.{k}: {name!r} is not defined under "
                              f"estimation.bands (have {sorted(bands)})")
    fs = config["fs"]
    for name, (lo, hi) in bands.items():
        if not 0 < lo < hi < fs / 2:
            raise ConfigError(f"invalid config key estimation.bands.{name}: ({lo}, {hi}) Hz must satisfy "
                              f"0 < low < high < fs/2 = {fs / 2} Hz")
    catalogue = load_tdi_catalogue(config["tdi"]["catalogue_extra"])
    from ..study.channel import channel_rotations

    check = config["variants"]["dws_bias_check"]
    gw = config["gw"]
    for key, channel in [*((f"variants.channels.{k}", c) for k, c in enumerate(config["variants"]["channels"])),
                         *((("variants.dws_bias_check.channel", check["channel"]),) if check["enabled"] else ()),
                         *((("gw.report.channel", gw["report"]["channel"]),) if gw["enabled"] else ())]:
        try:
            members = channel_rotations(channel, catalogue)
        except ValueError as exc:
            raise ConfigError(f"invalid config key {key}: {exc}") from None
        absent = [m for m in members if m not in config["tdi"]["channels"]]
        if absent:
            raise ConfigError(f"invalid config key {key}: {channel!r} needs TDI channels {absent}, "
                              "which tdi.channels does not compute")
    # a comparison figure is drawn when the run estimates all its panels (a reduced run skips it)
    for name, comp in config["figures"]["channel_comparisons"].items():
        key = f"figures.channel_comparisons.{name}"
        if comp["band"] not in bands:
            raise ConfigError(f"invalid config key {key}.band: {comp['band']!r} is not defined under estimation.bands")
        for k, ch in enumerate(comp["channels"]):
            try:
                channel_rotations(ch, catalogue)
            except ValueError as exc:
                raise ConfigError(f"invalid config key {key}.channels.{k}: {exc}") from None
    if check["enabled"] and check["band"] not in bands:
        raise ConfigError(f"invalid config key variants.dws_bias_check.band: {check['band']!r} is not in estimation.bands")
    if gw["enabled"] and gw["report"]["band"] not in bands:
        raise ConfigError(f"invalid config key gw.report.band: {gw['report']['band']!r} is not in estimation.bands")


def budget_variants(config: Mapping[str, Any]) -> list[str]:
    """Noise-budget figures to draw: the configured variants that this run includes (none on an
    imported lisainstrument file: the budget simulates tqpipe's own noises)."""
    if config.get("input", {}).get("lisainstrument"):
        return []
    run = {f"{m}_{mod}" for m in config["variants"]["modes"] for mod in config["variants"]["modulations"]}
    return [v for v in config["figures"]["noise_budget"]["variants"] if v in run]


def sweep_variants(config: Mapping[str, Any]) -> dict[str, list]:
    """Estimates of every sweep point: ``{"estimates": [(mode, modulation, channel)], "bands": [...]}``.
    They must lie inside the run's grid (the baseline point is the main run)."""
    main = config["variants"]
    bands = list(config["sweep"]["bands"] or main["bands"])
    outside = [b for b in bands if b not in main["bands"]]
    if outside:
        raise ConfigError(f"invalid config key sweep.bands: {outside} not in variants.bands")
    estimates = []
    for k, name in enumerate(config["sweep"]["estimates"]):
        mode, modulation, channel = name.split("_", 2)
        if mode not in main["modes"] or modulation not in main["modulations"] or channel not in main["channels"]:
            raise ConfigError(f"invalid config key sweep.estimates.{k}: {name!r} is not in the run's variant grid "
                              "(variants.modes/modulations/channels; the baseline point is the main run)")
        estimates.append((mode, modulation, channel))
    return {"estimates": estimates, "bands": bands}


def needs_noise_only(config: Mapping[str, Any]) -> bool:
    """Whether the estimates read the noise-only jitter product (the estimators whose table entry
    says so: ``corrected``, ``fd`` with its errors-in-variables correction)."""
    return estimators.needs_noise_only(config["estimation"])


def estimate_reads_noise_only(config: Mapping[str, Any]) -> bool:
    """Whether the estimate jobs take the noise-only jitter product as input: always on
    tqpipe's own simulation (the errors-in-variables prediction of every estimate needs the
    sensing noise alone, one extra jitter run per mode), never on an imported lisainstrument
    file, which has none (the prediction is then NaN with the reason; :func:`needs_noise_only`
    estimators are refused there)."""
    return config["input"]["lisainstrument"] is None
