"""Snakemake adapter of the noise-only closed-loop realisation (no physics here)."""

from tqpipe.dag.scripting import run_script
from tqpipe.stages import run_noise_only_jitter


def main(snakemake) -> None:
    run_noise_only_jitter(snakemake.params.stage, snakemake.input.orbits, snakemake.wildcards.mode,
                          snakemake.output.nc)


if __name__ == "__main__":
    run_script(main, snakemake)  # noqa: F821 - injected by Snakemake
