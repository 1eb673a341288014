"""Snakemake adapter of the figures of each estimate of one variant (residual, coefficients)."""

from tqpipe.dag.scripting import run_script
from tqpipe.stages.report import run_estimate_figures


def main(snakemake) -> None:
    run_estimate_figures(snakemake.params.stage, dict(snakemake.input.items()), dict(snakemake.output.items()),
                         dpi=snakemake.params.dpi)


if __name__ == "__main__":
    run_script(main, snakemake)  # noqa: F821 - injected by Snakemake
