"""Snakemake adapter of the summary, feasibility and allocation tables, claims and residual figures."""

from tqpipe.dag.scripting import run_script
from tqpipe.stages.report import run_report


def main(snakemake) -> None:
    out = dict(snakemake.output.items())
    tables = {k: out.pop(k) for k in ("summary", "feasibility", "allocation", "claims")}
    estimates = dict(snakemake.input.items())
    # markdown sections appended to the claims (sweep, Monte Carlo), when configured
    appendices = tuple(estimates.pop(k) for k in ("sensitivity_md", "monte_carlo_md") if k in estimates)
    run_report(snakemake.params.stage, estimates, tables, out, dpi=snakemake.params.dpi,
               appendices=appendices)


if __name__ == "__main__":
    run_script(main, snakemake)  # noqa: F821 - injected by Snakemake
