"""Snakemake adapter of the Monte Carlo aggregation (no physics here)."""

from tqpipe.stages.monte_carlo import run_monte_carlo
from tqpipe.dag.scripting import run_script


def main(snakemake) -> None:
    out = dict(snakemake.output.items())
    tables = {k: out.pop(k) for k in ("csv", "pulls", "md")}
    run_monte_carlo(snakemake.params.stage, snakemake.params.entries, list(snakemake.input), tables, out,
                    dpi=snakemake.params.dpi)


if __name__ == "__main__":
    run_script(main, snakemake)  # noqa: F821 - injected by Snakemake
