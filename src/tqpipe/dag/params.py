"""What each stage depends on: the part of a validated config passed through a rule's ``params:``.

A stage's products are rebuilt exactly when this part changes, so each function takes only the
keys its stage reads.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..study import sweep


def orbit_params(config: Mapping[str, Any]) -> dict:
    """The part of a validated config that the orbit stage depends on."""
    return {"duration": config["duration"], "fs": config["fs"], "seed": config["seed"],
            "orbit": dict(config["orbit"])}


def jitter_params(config: Mapping[str, Any]) -> dict:
    """The part of a validated config that the closed-loop stage depends on."""
    return {"duration": config["duration"], "fs": config["fs"], "seed": config["seed"],
            "closed_loop": dict(config["closed_loop"])}


def measurement_params(config: Mapping[str, Any]) -> dict:
    """The part of a validated config that the measurement stage depends on; ``gw`` (its sky
    position resolved) only when ``gw.enabled``: with it off nothing of the run changes."""
    out = {"seed": config["seed"], "noise": dict(config["noise"]), "ttl": dict(config["ttl"]),
           "instrument": dict(config["instrument"]), "fs": config["fs"], "duration": config["duration"]}
    if config["gw"]["enabled"]:
        out["gw"] = gw_section(config)
    return out


def gw_section(config: Mapping[str, Any]) -> dict:
    """The ``gw`` section with a null sky position replaced by the orbit's source."""
    from ..physics.gw import resolve_sky

    return resolve_sky(config["gw"], config["orbit"])


def gw_params(config: Mapping[str, Any]) -> dict:
    """The part of a validated config that ``results/gw.csv`` depends on: the estimate's and the
    TDI stage's (it repeats both, with and without the signal) and the ``gw`` section."""
    return {**estimate_params(config), "gw": gw_section(config)}


def import_params(config: Mapping[str, Any]) -> dict:
    """The part of a validated config that the lisainstrument import depends on."""
    return {"fs": config["fs"], "duration": config["duration"], "ttl": dict(config["ttl"]),
            "delay_order": config["instrument"]["delay_order"], "order": config["tdi"]["order"]}


def tdi_params(config: Mapping[str, Any]) -> dict:
    """The part of a validated config that the TDI stage depends on."""
    return {"fs": config["fs"], "tdi": dict(config["tdi"])}


def _curves(config: Mapping[str, Any]) -> dict:
    """The requirement section as the stages that draw its curves use it: the allocation's days
    are the report's alone (changing them must not rerun an estimate)."""
    return {k: v for k, v in config["requirement"].items() if k != "allocation_days"}


def estimate_params(config: Mapping[str, Any]) -> dict:
    """The part of a validated config that the estimation stage depends on."""
    return {"fs": config["fs"], "duration": config["duration"], "seed": config["seed"],
            "estimation": dict(config["estimation"]), "requirement": _curves(config),
            "tdi": dict(config["tdi"])}


def budget_params(config: Mapping[str, Any]) -> dict:
    """The part of a validated config that the noise-budget figure depends on."""
    return {"seed": config["seed"], "fs": config["fs"], "noise": dict(config["noise"]), "ttl": dict(config["ttl"]),
            # the budget is of the noise: the data defects (glitches, gaps) are not its business
            "instrument": {k: v for k, v in config["instrument"].items() if k not in ("glitches", "gaps")},
            "tdi": dict(config["tdi"]), "requirement": _curves(config),
            "budget_duration": config["figures"]["noise_budget"]["duration"]}


def sensitivity_params(config: Mapping[str, Any]) -> dict:
    """What the sensitivity summary needs: the sweep points and the durations per point."""
    pts = sweep.points(config)
    durations = {sweep.BASE: float(config["duration"])}
    durations.update({label: float(sweep.point_config(config, p)["duration"]) for label, p in pts.items()})
    channels = sorted(set(config["variants"]["channels"]))
    return {"points": {label: {"parameter": p.parameter, "value": p.value, "factor": p.factor,
                               "overrides": [list(o) for o in p.overrides]} for label, p in pts.items()},
            "durations": durations, "channels": channels, "bands": sorted(config["estimation"]["bands"])}
