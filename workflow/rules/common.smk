# Helpers shared by the rules. The config is validated (and defaults filled in from
# workflow/schemas/config.schema.yaml) here, when the DAG is built: an invalid value
# stops the run before any job starts, naming the key.
from tqpipe.config import validate_config
from tqpipe import stages

_validated = validate_config(config)
config.clear()
config.update(_validated)

RESULTS = "results"
LOGS = "logs"
BENCH = "benchmarks/out"


MODES = config["variants"]["modes"]
MODULATIONS = config["variants"]["modulations"]
VARIANTS = [f"{m}_{mod}" for m in MODES for mod in MODULATIONS]

wildcard_constraints:
    mode="|".join(stages.MODES),
    modulation="|".join(stages.MODULATIONS),


def jitter_figure_inputs(wildcards=None):
    """Jitter files the jitter figures read, keyed by variant."""
    return {v: f"{RESULTS}/jitter/{v}.nc" for v in VARIANTS}


def jitter_figure_outputs():
    """ASD figure per variant; the time-domain figure when both modes run."""
    out = {f"asd_{v}": f"{RESULTS}/figures/jitter_asd_{v}.png" for v in VARIANTS}
    if {"symmetric", "single"} <= set(MODES) and "off" in MODULATIONS:
        out["timedomain"] = f"{RESULTS}/figures/jitter_timedomain.png"
    return out


def all_outputs():
    """Final targets of the default run."""
    return [
        f"{RESULTS}/orbits.nc",
        f"{RESULTS}/figures/orbits.png",
        *[f"{RESULTS}/jitter/{v}.nc" for v in VARIANTS],
        *jitter_figure_outputs().values(),
        *[f"{RESULTS}/tdi/{v}.nc" for v in VARIANTS],
    ]
