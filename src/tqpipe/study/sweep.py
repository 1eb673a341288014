"""Parameter sweeps as config: one-at-a-time variations around the run's own config.

A ``sweep:`` section lists parameters, each a set of config paths moved together (e.g. the
ISI carrier and sideband readout levels) and either absolute ``values`` or ``factors`` of the
baseline value. Every value that differs from the baseline is a *point*, labelled by a
readable string (``dws_noise=x0.1``, ``ttl_magnitude=0.0003``, ``duration=86400``); the
baseline itself is the main run (label ``base``).

Upstream products are keyed by the part of a point that can change them: a stage's *key* is
the point's label if the parameter touches a config section the stage (or anything upstream)
reads, else ``base``. Changing a readout level therefore reuses the orbits and the
closed-loop jitter of the main run; only measurements, TDI and estimates are recomputed.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..config import ConfigError, validate_config

BASE = "base"

#: config sections read by each stage, cumulative along the chain
STAGE_SECTIONS: dict[str, tuple[str, ...]] = {}
_chain = [("orbits", ("duration", "fs", "seed", "orbit")), ("jitter", ("closed_loop",)),
          ("measurements", ("noise", "ttl", "instrument")), ("tdi", ("tdi",)), ("estimate", ("estimation",))]
_acc: tuple[str, ...] = ()
for _stage, _sections in _chain:
    _acc = _acc + _sections
    STAGE_SECTIONS[_stage] = _acc
STAGES = tuple(STAGE_SECTIONS)


@dataclass(frozen=True)
class Point:
    """One sweep point: its label, the swept parameter and value, and the config overrides."""

    label: str
    parameter: str
    value: float  # absolute value of the first path
    factor: float  # value / baseline value
    overrides: tuple[tuple[str, float], ...]  # (dotted path, value)

    def sections(self) -> set[str]:
        return {path.split(".")[0] for path, _ in self.overrides}


def _get(config: Mapping[str, Any], path: str, key: str) -> Any:
    node: Any = config
    for part in path.split("."):
        if not isinstance(node, Mapping) or part not in node:
            raise ConfigError(f"invalid config key {key}: {path!r} is not a config path")
        node = node[part]
    if isinstance(node, bool) or not isinstance(node, (int, float)):
        raise ConfigError(f"invalid config key {key}: {path!r} is not a number (got {node!r})")
    return node


def _set(config: dict, path: str, value: float) -> None:
    parts = path.split(".")
    node = config
    for part in parts[:-1]:
        node = node[part]
    old = node[parts[-1]]
    # an integer key (e.g. an order) stays an integer when the swept value is integral
    node[parts[-1]] = int(value) if isinstance(old, int) and float(value).is_integer() else float(value)


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def points(config: Mapping[str, Any]) -> dict[str, Point]:
    """The sweep points of a validated config (label -> Point), baseline values left out."""
    sweep = config.get("sweep", {})
    out: dict[str, Point] = {}
    for k, par in enumerate(sweep.get("parameters", [])):
        key = f"sweep.parameters.{k}"
        name, paths = par["name"], list(par["paths"])
        base = [float(_get(config, p, f"{key}.paths.{j}")) for j, p in enumerate(paths)]
        if ("values" in par) == ("factors" in par):
            raise ConfigError(f"invalid config key {key}: give exactly one of 'values' or 'factors'")
        if "factors" in par:
            settings = [(f, [b * f for b in base]) for f in par["factors"]]
            label_of = (lambda f, v: f"{name}=x{_fmt(f)}")
        else:
            if len(paths) != 1:
                raise ConfigError(f"invalid config key {key}: 'values' needs a single path; use 'factors' "
                                  "to move several paths together")
            settings = [(v / base[0] if base[0] else float("inf"), [v]) for v in par["values"]]
            label_of = (lambda f, v: f"{name}={_fmt(v[0])}")
        for factor, vals in settings:
            if all(abs(v - b) <= 1e-12 * max(abs(b), 1e-300) for v, b in zip(vals, base)):
                continue  # the baseline: the main run
            label = label_of(factor, vals)
            if label in out:
                raise ConfigError(f"invalid config key {key}: point {label!r} is listed twice")
            out[label] = Point(label, name, float(vals[0]), float(factor), tuple(zip(paths, map(float, vals))))
    return out


def point_config(config: Mapping[str, Any], point: Point | None) -> dict:
    """The validated config of a point (the baseline for ``None``), without its sweep section.

    A point uses ``sweep.estimators`` when given (the baseline keeps ``estimation.estimators``)."""
    cfg = copy.deepcopy(dict(config))
    sweep_cfg = cfg.pop("sweep", None) or {}
    if point is not None:
        for path, value in point.overrides:
            _set(cfg, path, value)
        if sweep_cfg.get("estimators"):
            cfg["estimation"] = dict(cfg["estimation"], estimators=list(sweep_cfg["estimators"]))
    try:
        return validate_config(cfg)
    except ConfigError as exc:
        raise ConfigError(f"sweep point {point.label if point else BASE}: {exc}") from None


def stage_key(point: Point | None, stage: str) -> str:
    """Key of the product of ``stage`` at ``point``: its label if the point can change it."""
    if point is None:
        return BASE
    if stage not in STAGE_SECTIONS:
        raise ValueError(f"unknown stage {stage!r}; have {STAGES}")
    return point.label if point.sections() & set(STAGE_SECTIONS[stage]) else BASE


def upstream_key(all_points: Mapping[str, Point], key: str, stage: str) -> str:
    """Key of the ``stage`` product that a product with ``key`` (of a later stage) reads."""
    return BASE if key == BASE else stage_key(all_points[key], stage)
