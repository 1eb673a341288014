"""Snakemake adapter of the lisainstrument import (no physics here)."""

from tqpipe.dag.scripting import run_script
from tqpipe.stages import run_import_lisainstrument


def main(snakemake) -> None:
    run_import_lisainstrument(snakemake.params.stage, snakemake.input.h5,
                              {"orbits": snakemake.output.orbits, "jitter": snakemake.output.jitter,
                               "measurements": snakemake.output.measurements},
                              derived=snakemake.params.derived)


if __name__ == "__main__":
    run_script(main, snakemake)  # noqa: F821 - injected by Snakemake
