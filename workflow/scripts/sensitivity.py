"""Snakemake adapter of the sensitivity summary (no physics here)."""

from tqpipe.dag.scripting import run_script
from tqpipe.stages import run_sensitivity


def main(snakemake) -> None:
    out = snakemake.output
    run_sensitivity(snakemake.params.stage, snakemake.params.entries, list(snakemake.input), out.csv, out.md,
                    out.figure, dpi=snakemake.params.dpi)


if __name__ == "__main__":
    run_script(main, snakemake)  # noqa: F821 - injected by Snakemake
