# Monte Carlo over seeds (config `monte_carlo:`, tqpipe.study.monte_carlo). Every stage after the
# orbits runs once per seed under results/monte_carlo/seed{seed}/, with the seed of the jitter,
# noise-only jitter, measurements, TDI and estimation replaced; the orbits (and their ranging
# bias) are the main run's results/orbits.nc, shared by every seed. Each rule is its main-run
# rule with the seed's inputs, outputs and parameters (resources: the same duration).
if MC["enabled"]:

    wildcard_constraints:
        seed="|".join(str(s) for s in sorted(MC_SEEDS, key=lambda s: len(str(s)), reverse=True)),

    use rule jitter as mc_jitter with:
        output:
            nc=f"{MC_DIR}/seed{{seed}}/jitter/{{mode}}_{{modulation}}.nc",
        params:
            code=CODE_HASH,
            stage=lambda wildcards: stage_params.jitter_params(mc_config(wildcards.seed)),
        log:
            f"{LOGS}/monte_carlo/seed{{seed}}/jitter/{{mode}}_{{modulation}}.log",
        benchmark:
            f"{BENCH}/monte_carlo/seed{{seed}}/jitter/{{mode}}_{{modulation}}.tsv"

    use rule jitter_noise_only as mc_jitter_noise_only with:
        output:
            nc=f"{MC_DIR}/seed{{seed}}/jitter/{{mode}}_noise_only.nc",
        params:
            code=CODE_HASH,
            stage=lambda wildcards: stage_params.jitter_params(mc_config(wildcards.seed)),
        log:
            f"{LOGS}/monte_carlo/seed{{seed}}/jitter/{{mode}}_noise_only.log",
        benchmark:
            f"{BENCH}/monte_carlo/seed{{seed}}/jitter/{{mode}}_noise_only.tsv"

    use rule measurements as mc_measurements with:
        input:
            orbits=f"{RESULTS}/orbits.nc",
            jitter=f"{MC_DIR}/seed{{seed}}/jitter/{{mode}}_{{modulation}}.nc",
        output:
            nc=f"{MC_DIR}/seed{{seed}}/measurements/{{mode}}_{{modulation}}.nc",
        params:
            code=CODE_HASH,
            stage=lambda wildcards: stage_params.measurement_params(mc_config(wildcards.seed)),
        log:
            f"{LOGS}/monte_carlo/seed{{seed}}/measurements/{{mode}}_{{modulation}}.log",
        benchmark:
            f"{BENCH}/monte_carlo/seed{{seed}}/measurements/{{mode}}_{{modulation}}.tsv"

    use rule tdi as mc_tdi with:
        input:
            orbits=f"{RESULTS}/orbits.nc",
            measurements=f"{MC_DIR}/seed{{seed}}/measurements/{{mode}}_{{modulation}}.nc",
            catalogue=CATALOGUE_EXTRA,
        output:
            nc=f"{MC_DIR}/seed{{seed}}/tdi/{{mode}}_{{modulation}}.nc",
        log:
            f"{LOGS}/monte_carlo/seed{{seed}}/tdi/{{mode}}_{{modulation}}.log",
        benchmark:
            f"{BENCH}/monte_carlo/seed{{seed}}/tdi/{{mode}}_{{modulation}}.tsv"

    use rule estimate as mc_estimate with:
        input:
            unpack(mc_estimate_inputs),
        output:
            [f"{MC_DIR}/seed{{seed}}/estimates/{{mode}}_{{modulation}}_{{channel}}_{band}.nc" for band in ESTIMATE_BANDS],
        params:
            code=CODE_HASH,
            stage=lambda wildcards: stage_params.estimate_params(mc_config(wildcards.seed)),
            bands=ESTIMATE_BANDS,
            dws_bias=0.0,
        log:
            f"{LOGS}/monte_carlo/seed{{seed}}/estimates/{{mode}}_{{modulation}}_{{channel}}.log",
        benchmark:
            f"{BENCH}/monte_carlo/seed{{seed}}/estimates/{{mode}}_{{modulation}}_{{channel}}.tsv"

    # claim 7 per seed: the DWS-bias re-estimate of the seed's own data
    use rule estimate_dwsbias as mc_estimate_dwsbias with:
        input:
            unpack(mc_estimate_inputs),
        output:
            f"{MC_DIR}/seed{{seed}}/estimates/{{mode}}_{{modulation}}_{{channel}}_{{band}}{BIAS_SUFFIX}.nc",
        params:
            code=CODE_HASH,
            stage=lambda wildcards: stage_params.estimate_params(mc_config(wildcards.seed)),
            bands=lambda wildcards: [wildcards.band],
            dws_bias=float(BIAS_CHECK["bias"]),
        log:
            f"{LOGS}/monte_carlo/seed{{seed}}/estimates/{{mode}}_{{modulation}}_{{channel}}_{{band}}{BIAS_SUFFIX}.log",
        benchmark:
            f"{BENCH}/monte_carlo/seed{{seed}}/estimates/{{mode}}_{{modulation}}_{{channel}}_{{band}}{BIAS_SUFFIX}.tsv"

    rule monte_carlo:
        input:
            mc_inputs(),
        output:
            csv=in_report(f"{RESULTS}/monte_carlo.csv", "monte_carlo_table", "Tables", table="monte_carlo.csv"),
            pulls=in_report(f"{RESULTS}/monte_carlo_pulls.csv", "monte_carlo_table", "Tables",
                            table="monte_carlo_pulls.csv"),
            md=in_report(f"{RESULTS}/monte_carlo.md", "monte_carlo_table", "Tables", table="monte_carlo.md"),
            **mc_figure_report(),
        params:
            code=CODE_HASH,  # rerun when the tqpipe source changes (params trigger)
            stage=monte_carlo_stage.monte_carlo_params(config),
            entries=mc_entries(),
            dpi=config["figures"]["dpi"],
        log:
            f"{LOGS}/monte_carlo.log",
        benchmark:
            f"{BENCH}/monte_carlo.tsv"
        threads: 1
        resources:
            **job_resources("monte_carlo"),
        conda:
            "../envs/tqpipe.yaml"
        script:
            "../scripts/monte_carlo.py"
