"""Snakemake adapter of the summary, claims and residual figures."""

from tqpipe.scripting import run_script
from tqpipe.stages import run_report


def main(snakemake) -> None:
    out = dict(snakemake.output.items())
    summary, claims = out.pop("summary"), out.pop("claims")
    run_report(snakemake.params.stage, dict(snakemake.input.items()), summary, claims, out,
               dpi=snakemake.params.dpi)


if __name__ == "__main__":
    run_script(main, snakemake)  # noqa: F821 - injected by Snakemake
