"""Snakemake adapter of the summary, claims and residual figures."""

from tqpipe.scripting import run_script
from tqpipe.stages import run_report


def main(snakemake) -> None:
    out = dict(snakemake.output.items())
    summary, claims = out.pop("summary"), out.pop("claims")
    estimates = dict(snakemake.input.items())
    # markdown sections appended to the claims (sweep, Monte Carlo), when configured
    appendices = tuple(estimates.pop(k) for k in ("sensitivity_md", "monte_carlo_md") if k in estimates)
    run_report(snakemake.params.stage, estimates, summary, claims, out, dpi=snakemake.params.dpi,
               appendices=appendices)


if __name__ == "__main__":
    run_script(main, snakemake)  # noqa: F821 - injected by Snakemake
