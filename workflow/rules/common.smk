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


def all_outputs():
    """Final targets of the default run."""
    return [
        f"{RESULTS}/orbits.nc",
        f"{RESULTS}/figures/orbits.png",
    ]
