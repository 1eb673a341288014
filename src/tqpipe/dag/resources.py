"""What a job of each stage needs from the scheduler: memory and run time, from the data length.

A linear model per stage, ``mem = base + per_sample * n`` with n the samples of the run (the
closed loop adds its transient), fitted to the peak resident memory and wall time that
``benchmarks/summarize.py`` measured at paper scale (1 day, 432 000 samples) and 3 days,
with 25 % headroom on memory and 4x on time (a loaded node). The numbers are the scheduler's
requests (``resources:`` of every rule, and what a cluster profile submits), not limits the
pipeline enforces.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

from ..estimation.estimators import memory_mb_per_sample

#: stage -> (base MB, MB per sample, wall seconds per 1e5 samples at 1 day, measured)
MODEL: dict[str, tuple[float, float, float]] = {
    "orbits": (200.0, 1.0e-3, 2.0),
    "jitter": (300.0, 2.0e-3, 4.5),
    "jitter_figures": (300.0, 2.5e-3, 3.0),
    "measurements": (300.0, 3.5e-3, 11.0),
    "tdi": (300.0, 2.0e-3, 22.0),
    "estimate": (500.0, 7.5e-3, 28.0),
    # not benchmarked at paper scale: two estimates of one band one after the other and the TDI of the signal
    "gw": (500.0, 7.5e-3, 78.0),
    "budget": (300.0, 2.0e-3, 22.0),
    "report": (500.0, 0.0, 11.0),
    "estimate_figures": (500.0, 0.0, 11.0),  # the report's per-estimate figures of one variant
    "sensitivity": (500.0, 0.0, 5.0),
    "monte_carlo": (500.0, 0.0, 11.0),  # as the report: reads estimate spectra, draws figures
    # not benchmarked at paper scale: the measurement stage's model (measured 1.6 s for 14 400 samples)
    "import_lisainstrument": (300.0, 3.5e-3, 11.0),
}
MEMORY_HEADROOM = 1.25
TIME_HEADROOM = 4.0
#: no job is scheduled for less than this (minutes): start-up and imports
MIN_RUNTIME = 5


def peak_memory_mb(stage: str, config: Mapping[str, Any]) -> float:
    """Measured peak memory (MB, no headroom) of one job of ``stage`` for a validated config: the
    one memory model, read by the scheduler requests and by the config check against this machine."""
    if stage not in MODEL:
        raise KeyError(f"no resource model for stage {stage!r}; known: {sorted(MODEL)}")
    base, per_sample, _ = MODEL[stage]
    if stage in ("estimate", "gw"):  # what the estimators add (fd: its full-length transforms and bound series)
        per_sample += memory_mb_per_sample(config["estimation"]["estimators"])
    return base + per_sample * job_samples(stage, config)


def job_samples(stage: str, config: Mapping[str, Any]) -> float:
    """Samples one job of ``stage`` holds: the run's, plus the closed loop's transient; the budget's own duration."""
    duration = float(config["duration"])
    if stage == "jitter":
        duration += float(config["closed_loop"]["transient"])
    if stage == "budget":
        duration = float(config["figures"]["noise_budget"]["duration"])
    return duration * float(config["fs"])


def job_resources(stage: str, config: Mapping[str, Any], tasks: int = 1) -> dict[str, int]:
    """``{"mem_mb", "runtime"}`` (MB, minutes) of one job of ``stage`` for a validated config.
    ``tasks``: the job does that many of the stage's tasks one after the other (the null channels
    of a variant's estimate job), each the memory of one, so the run time alone grows."""
    if tasks < 1:
        raise ValueError(f"job_resources: tasks must be at least 1, got {tasks!r}")
    mem = MEMORY_HEADROOM * peak_memory_mb(stage, config)
    runtime = tasks * TIME_HEADROOM * MODEL[stage][2] * job_samples(stage, config) / 1e5 / 60.0
    return {"mem_mb": int(math.ceil(mem)), "runtime": max(MIN_RUNTIME, int(math.ceil(runtime)))}


def rule_resources(stage: str, config_of: Callable[[str], Mapping[str, Any]]) -> dict[str, Callable]:
    """Per-job ``resources:`` callables of a rule whose jobs have their own config, found by
    ``config_of(wildcards.key)`` (a sweep point)."""
    def pick(key: str) -> Callable:
        return lambda wildcards: job_resources(stage, config_of(wildcards.key))[key]
    return {"mem_mb": pick("mem_mb"), "runtime": pick("runtime")}
