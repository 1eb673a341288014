"""Argument checks shared by the closed-loop modules: mode, sampling rate, config section."""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from typing import Any

from ...config import load_schema

MODES: tuple[str, ...] = ("symmetric", "single")
LOOPS: tuple[str, ...] = ("roll", "pitch", "yaw", "mosa")
AXES: tuple[str, ...] = ("roll", "pitch", "yaw")


def check_mode(mode: Any) -> str:
    """``mode`` if it is one of :data:`MODES`, else ``ValueError``."""
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    return mode


def check_positive(name: str, value: Any, unit: str) -> float:
    """``value`` as a positive finite float, else ``ValueError`` naming ``name`` and ``unit``."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = math.nan
    if not (math.isfinite(x) and x > 0):
        raise ValueError(f"{name} must be a positive number ({unit}), got {value!r}")
    return x


def check_fs(fs: Any) -> float:
    """``fs`` as a positive finite float (Hz), else ``ValueError``."""
    return check_positive("fs", fs, "Hz")


@functools.lru_cache(maxsize=1)
def _section_keys() -> frozenset[str]:
    # the key names (not the values) of the schema: its defaults stay in the schema alone
    return frozenset(load_schema()["properties"]["closed_loop"]["properties"])


def check_section(cfg: Any) -> Mapping[str, Any]:
    """``cfg`` if it is a validated ``closed_loop`` section (every schema key present).

    The values were checked by :func:`tqpipe.config.validate_config` and
    :func:`tqpipe.dag.validate.check_config`; a partial mapping would silently lack defaults."""
    if not isinstance(cfg, Mapping):
        raise ValueError(f"cfg must be the validated closed_loop config section, got {type(cfg).__name__}")
    missing = sorted(_section_keys() - set(cfg))
    if missing:
        raise ValueError(f"cfg lacks closed_loop keys {missing}: pass the validated section "
                         "tqpipe.config.validate_config(config)['closed_loop']")
    return cfg
