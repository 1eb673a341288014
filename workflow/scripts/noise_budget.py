"""Snakemake adapter of the noise-budget figure."""

from tqpipe.stages import run_noise_budget
from tqpipe.dag.scripting import run_script


def main(snakemake) -> None:
    run_noise_budget(snakemake.params.stage, snakemake.input.orbits, snakemake.input.jitter,
                     snakemake.output.figure, out=snakemake.output.nc, dpi=snakemake.params.dpi)


if __name__ == "__main__":
    run_script(main, snakemake)  # noqa: F821 - injected by Snakemake
