# One estimate of one null channel: its regressors are built once and fitted in every band. The
# grid's estimates come from rule estimate below; this rule makes any other (the DWS-bias
# check's reference when it lies outside the grid) and is the base of the DWS-bias and sweep rules.
rule estimate_channel:
    input:
        orbits=result(ORBITS),
        jitter=result(JITTER),
        measurements=result(MEASUREMENTS),
        tdi=rules.tdi.output.nc,
        catalogue=CATALOGUE_EXTRA,
        **noise_only_input(result(NOISE_ONLY_JITTER)),
    output:
        # in the order of params.bands: the script pairs them
        expand(result(ESTIMATE), band=ESTIMATE_BANDS, allow_missing=True),
    params:
        **rule_params(stage=stage_params.estimate_params(config), channels=lambda wildcards: [wildcards.channel],
                      bands=ESTIMATE_BANDS, dws_bias=0.0),
    log:
        job_record("log", ESTIMATE_JOB),
    benchmark:
        job_record("benchmark", ESTIMATE_JOB)
    threads: 1
    resources:
        **job_resources("estimate"),
    conda:
        "../envs/tqpipe.yaml"
    script:
        "../scripts/estimate.py"


# One job per variant of the grid: its null channels one after the other, on inputs read once,
# with the bound's spectra in X, Y, Z (which do not depend on the null channel) computed once
# (tqpipe.stages.run_estimates). Each product is the one rule estimate_channel would write.
use rule estimate_channel as estimate with:
    output:
        grid_estimates(result(ESTIMATE)),
    params:
        **rule_params(stage=stage_params.estimate_params(config), channels=CHANNELS, bands=ESTIMATE_BANDS,
                      dws_bias=0.0),
    log:
        job_record("log", VARIANT_ESTIMATE_JOB),
    benchmark:
        job_record("benchmark", VARIANT_ESTIMATE_JOB)
    wildcard_constraints:
        mode="|".join(MODES),
        modulation="|".join(MODULATIONS),
    resources:
        **job_resources("estimate", len(CHANNELS)),


ruleorder: estimate > estimate_channel


# The claim-7 check: the same fit with a constant bias added to every measured DWS angle.
use rule estimate_channel as estimate_dwsbias with:
    output:
        result(DWSBIAS_ESTIMATE),
    params:
        **rule_params(stage=stage_params.estimate_params(config), channels=lambda wildcards: [wildcards.channel],
                      bands=lambda wildcards: [wildcards.band], dws_bias=float(BIAS_CHECK["bias"])),
    log:
        job_record("log", DWSBIAS_ESTIMATE),
    benchmark:
        job_record("benchmark", DWSBIAS_ESTIMATE)
