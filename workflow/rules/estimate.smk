# One job per channel: its regressors are built once and fitted in every band.
rule estimate:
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
        **rule_params(stage=stage_params.estimate_params(config), bands=ESTIMATE_BANDS, dws_bias=0.0),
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


# The claim-7 check: the same fit with a constant bias added to every measured DWS angle.
use rule estimate as estimate_dwsbias with:
    output:
        result(DWSBIAS_ESTIMATE),
    params:
        **rule_params(stage=stage_params.estimate_params(config), bands=lambda wildcards: [wildcards.band],
                      dws_bias=float(BIAS_CHECK["bias"])),
    log:
        job_record("log", DWSBIAS_ESTIMATE),
    benchmark:
        job_record("benchmark", DWSBIAS_ESTIMATE)
