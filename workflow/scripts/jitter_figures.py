"""Snakemake adapter of the jitter figures."""

from tqpipe.dag.scripting import run_script
from tqpipe.stages import run_jitter_figures


def main(snakemake) -> None:
    run_jitter_figures(dict(snakemake.input.items()), dict(snakemake.output.items()),
                       dpi=snakemake.params.dpi)


if __name__ == "__main__":
    run_script(main, snakemake)  # noqa: F821 - injected by Snakemake
