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
            nc=result(JITTER, MC_SEED_RUN),
        params:
            **mc_params(stage_params.jitter_params),
        log:
            job_record("log", JITTER, MC_SEED_RUN),
        benchmark:
            job_record("benchmark", JITTER, MC_SEED_RUN)

    use rule jitter_noise_only as mc_jitter_noise_only with:
        output:
            nc=result(NOISE_ONLY_JITTER, MC_SEED_RUN),
        params:
            **mc_params(stage_params.jitter_params),
        log:
            job_record("log", NOISE_ONLY_JITTER, MC_SEED_RUN),
        benchmark:
            job_record("benchmark", NOISE_ONLY_JITTER, MC_SEED_RUN)

    use rule measurements as mc_measurements with:
        input:
            orbits=rules.orbits.output.nc,
            jitter=rules.mc_jitter.output.nc,
        output:
            nc=result(MEASUREMENTS, MC_SEED_RUN),
        params:
            **mc_params(stage_params.measurement_params),
        log:
            job_record("log", MEASUREMENTS, MC_SEED_RUN),
        benchmark:
            job_record("benchmark", MEASUREMENTS, MC_SEED_RUN)

    # the TDI parameters hold no seed: those of the main run
    use rule tdi as mc_tdi with:
        input:
            orbits=rules.orbits.output.nc,
            measurements=rules.mc_measurements.output.nc,
            catalogue=CATALOGUE_EXTRA,
        output:
            nc=result(TDI, MC_SEED_RUN),
        log:
            job_record("log", TDI, MC_SEED_RUN),
        benchmark:
            job_record("benchmark", TDI, MC_SEED_RUN)

    MC_ESTIMATE_INPUTS = dict(orbits=rules.orbits.output.nc, jitter=rules.mc_jitter.output.nc,
                              measurements=rules.mc_measurements.output.nc, tdi=rules.mc_tdi.output.nc,
                              catalogue=CATALOGUE_EXTRA, **noise_only_input(rules.mc_jitter_noise_only.output.nc))

    # the seed's grid: one job per variant, as rule estimate
    use rule estimate as mc_estimate with:
        input:
            **MC_ESTIMATE_INPUTS,
        output:
            grid_estimates(result(ESTIMATE, MC_SEED_RUN)),
        params:
            **mc_params(stage_params.estimate_params, channels=CHANNELS, bands=ESTIMATE_BANDS, dws_bias=0.0),
        log:
            job_record("log", VARIANT_ESTIMATE_JOB, MC_SEED_RUN),
        benchmark:
            job_record("benchmark", VARIANT_ESTIMATE_JOB, MC_SEED_RUN)

    # an estimate of the seed outside its grid (the DWS-bias check's reference), as rule estimate_channel
    use rule estimate_channel as mc_estimate_channel with:
        input:
            **MC_ESTIMATE_INPUTS,
        output:
            expand(result(ESTIMATE, MC_SEED_RUN), band=ESTIMATE_BANDS, allow_missing=True),
        params:
            **mc_params(stage_params.estimate_params, channels=lambda wildcards: [wildcards.channel],
                        bands=ESTIMATE_BANDS, dws_bias=0.0),
        log:
            job_record("log", ESTIMATE_JOB, MC_SEED_RUN),
        benchmark:
            job_record("benchmark", ESTIMATE_JOB, MC_SEED_RUN)

    ruleorder: mc_estimate > mc_estimate_channel

    # claim 7 per seed: the DWS-bias re-estimate of the seed's own data (mc_estimate's inputs)
    use rule mc_estimate_channel as mc_estimate_dwsbias with:
        output:
            result(DWSBIAS_ESTIMATE, MC_SEED_RUN),
        params:
            **mc_params(stage_params.estimate_params, channels=lambda wildcards: [wildcards.channel],
                        bands=lambda wildcards: [wildcards.band], dws_bias=float(BIAS_CHECK["bias"])),
        log:
            job_record("log", DWSBIAS_ESTIMATE, MC_SEED_RUN),
        benchmark:
            job_record("benchmark", DWSBIAS_ESTIMATE, MC_SEED_RUN)

    rule monte_carlo:
        input:
            mc_inputs(),
        output:
            **table_report(MC_TABLES, "monte_carlo_table"),
            **mc_figure_report(),
        params:
            **rule_params(stage=monte_carlo_stage.monte_carlo_params(config), entries=mc_entries(),
                          dpi=config["figures"]["dpi"]),
        log:
            job_record("log", "monte_carlo"),
        benchmark:
            job_record("benchmark", "monte_carlo")
        threads: 1
        resources:
            **job_resources("monte_carlo"),
        conda:
            "../envs/tqpipe.yaml"
        script:
            "../scripts/monte_carlo.py"
