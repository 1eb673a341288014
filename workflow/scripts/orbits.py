"""Snakemake adapter of the orbit stage (no physics here)."""

from tqpipe.dag.scripting import run_script
from tqpipe.stages import run_orbits


def main(snakemake) -> None:
    run_orbits(snakemake.params.stage, snakemake.output.nc, figure=snakemake.output.figure,
               dpi=snakemake.params.dpi)


if __name__ == "__main__":
    run_script(main, snakemake)  # noqa: F821 - injected by Snakemake
