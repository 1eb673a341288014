"""Snakemake adapter of the estimation stage (no physics here)."""

from tqpipe.scripting import run_script
from tqpipe.stages import run_estimate


def main(snakemake) -> None:
    inp = snakemake.input
    run_estimate(snakemake.params.stage, inp.orbits, inp.jitter, inp.measurements, inp.tdi,
                 snakemake.wildcards.channel, dict(zip(snakemake.params.bands, snakemake.output)),
                 dws_bias=snakemake.params.dws_bias)


if __name__ == "__main__":
    run_script(main, snakemake)  # noqa: F821 - injected by Snakemake
