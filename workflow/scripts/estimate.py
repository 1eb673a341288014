"""Snakemake adapter of the estimation stage (no physics here)."""

from tqpipe.dag.scripting import run_script
from tqpipe.stages import ESTIMATE_INPUTS, run_estimate


def main(snakemake) -> None:
    inp = snakemake.input
    # noise_only is declared when dag.variants.estimate_reads_noise_only (all but an imported lisainstrument file)
    inputs = {k: inp[k] for k in (*ESTIMATE_INPUTS, "noise_only") if k in inp.keys()}
    run_estimate(snakemake.params.stage, inputs, snakemake.wildcards.channel,
                 dict(zip(snakemake.params.bands, snakemake.output)), dws_bias=snakemake.params.dws_bias)


if __name__ == "__main__":
    run_script(main, snakemake, keep_freed_memory=True)  # noqa: F821 - injected by Snakemake
