"""Snakemake adapter of the estimation stage (no physics here)."""

from tqpipe.dag.scripting import run_script
from tqpipe.stages import ESTIMATE_INPUTS, run_estimates


def main(snakemake) -> None:
    inp = snakemake.input
    # noise_only is declared when dag.variants.estimate_reads_noise_only (all but an imported lisainstrument file)
    inputs = {k: inp[k] for k in (*ESTIMATE_INPUTS, "noise_only") if k in inp.keys()}
    channels, bands = list(snakemake.params.channels), list(snakemake.params.bands)
    if len(snakemake.output) != len(channels) * len(bands):
        raise ValueError(f"rule {snakemake.rule}: {len(snakemake.output)} outputs for channels {channels} "
                         f"x bands {bands}")
    # the rule lists the outputs channel by channel, each in the order of params.bands
    paths = iter(snakemake.output)
    outputs = {channel: {band: next(paths) for band in bands} for channel in channels}
    run_estimates(snakemake.params.stage, inputs, outputs, dws_bias=snakemake.params.dws_bias)


if __name__ == "__main__":
    run_script(main, snakemake, keep_freed_memory=True)  # noqa: F821 - injected by Snakemake
