# One job per channel: its regressors are built once and fitted in every band.
rule estimate:
    input:
        orbits=f"{RESULTS}/orbits.nc",
        jitter=f"{RESULTS}/jitter/{{mode}}_{{modulation}}.nc",
        measurements=f"{RESULTS}/measurements/{{mode}}_{{modulation}}.nc",
        tdi=f"{RESULTS}/tdi/{{mode}}_{{modulation}}.nc",
        catalogue=CATALOGUE_EXTRA,
        **noise_only_input(f"{RESULTS}/jitter/{{mode}}_noise_only.nc"),
    output:
        [f"{RESULTS}/estimates/{{mode}}_{{modulation}}_{{channel}}_{band}.nc" for band in ESTIMATE_BANDS],
    params:
        code=CODE_HASH,  # rerun when the tqpipe source changes (params trigger)
        stage=stage_params.estimate_params(config),
        bands=ESTIMATE_BANDS,
        dws_bias=0.0,
    log:
        f"{LOGS}/estimates/{{mode}}_{{modulation}}_{{channel}}.log",
    benchmark:
        f"{BENCH}/estimates/{{mode}}_{{modulation}}_{{channel}}.tsv"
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
        f"{RESULTS}/estimates/{{mode}}_{{modulation}}_{{channel}}_{{band}}{BIAS_SUFFIX}.nc",
    params:
        code=CODE_HASH,  # rerun when the tqpipe source changes (params trigger)
        stage=stage_params.estimate_params(config),
        bands=lambda wildcards: [wildcards.band],
        dws_bias=float(BIAS_CHECK["bias"]),
    log:
        f"{LOGS}/estimates/{{mode}}_{{modulation}}_{{channel}}_{{band}}{BIAS_SUFFIX}.log",
    benchmark:
        f"{BENCH}/estimates/{{mode}}_{{modulation}}_{{channel}}_{{band}}{BIAS_SUFFIX}.tsv"
