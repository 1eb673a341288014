"""Snakemake adapter of the summary, claims and residual figures."""

from tqpipe.scripting import run_script
from tqpipe.stages import run_report


def main(snakemake) -> None:
    out = dict(snakemake.output.items())
    summary, claims = out.pop("summary"), out.pop("claims")
    estimates = dict(snakemake.input.items())
    sensitivity = estimates.pop("sensitivity_md", None)
    run_report(snakemake.params.stage, estimates, summary, claims, out, dpi=snakemake.params.dpi,
               sensitivity_md=sensitivity)


if __name__ == "__main__":
    run_script(main, snakemake)  # noqa: F821 - injected by Snakemake
