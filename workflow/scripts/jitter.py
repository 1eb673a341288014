"""Snakemake adapter of the closed-loop jitter stage (no physics here)."""

from tqpipe.dag.scripting import run_script
from tqpipe.stages import run_jitter


def main(snakemake) -> None:
    run_jitter(snakemake.params.stage, snakemake.input.orbits, snakemake.wildcards.mode,
               snakemake.wildcards.modulation, snakemake.output.nc)


if __name__ == "__main__":
    run_script(main, snakemake)  # noqa: F821 - injected by Snakemake
