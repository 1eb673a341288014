"""Snakemake adapter of the TDI stage (no physics here)."""

from tqpipe.dag.scripting import run_script
from tqpipe.stages import run_tdi_stage


def main(snakemake) -> None:
    run_tdi_stage(snakemake.params.stage, snakemake.input.orbits, snakemake.input.measurements,
                  snakemake.output.nc)


if __name__ == "__main__":
    run_script(main, snakemake, keep_freed_memory=True)  # noqa: F821 - injected by Snakemake
