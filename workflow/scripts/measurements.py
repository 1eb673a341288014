"""Snakemake adapter of the measurement stage (no physics here)."""

from tqpipe.dag.scripting import run_script
from tqpipe.stages import run_measurements


def main(snakemake) -> None:
    run_measurements(snakemake.params.stage, snakemake.input.orbits, snakemake.input.jitter, snakemake.output.nc)


if __name__ == "__main__":
    run_script(main, snakemake, keep_freed_memory=True)  # noqa: F821 - injected by Snakemake
