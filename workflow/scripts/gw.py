"""Snakemake adapter of the GW stage (no physics here)."""

from tqpipe.dag.scripting import run_script
from tqpipe.stages.gw import GW_INPUTS, run_gw


def main(snakemake) -> None:
    inp = snakemake.input
    inputs = {k: inp[k] for k in (*GW_INPUTS, "noise_only") if k in inp.keys()}
    run_gw(snakemake.params.stage, inputs, snakemake.output.csv)


if __name__ == "__main__":
    run_script(main, snakemake)  # noqa: F821 - injected by Snakemake
