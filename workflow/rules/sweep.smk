# One-at-a-time parameter sweep (config `sweep:`, tqpipe.study.sweep). A product is keyed by the
# point's label only if the swept parameter can change it; otherwise the main run's file is
# used, so a readout-level sweep reruns no orbits or jitter. Each sweep rule is its main-run
# rule with the point's inputs, outputs, parameters and resources.
if SWEEP_POINTS:

    wildcard_constraints:
        key="|".join(re.escape(k) for k in sorted(SWEEP_POINTS, key=len, reverse=True)),

    use rule orbits as sweep_orbits with:
        output:
            nc=result(ORBITS, SWEEP_POINT_RUN),
            figure=in_report(result("orbits.png", SWEEP_POINT_RUN), "sweep_orbits", "Sensitivity", "Sweep orbits",
                             point="{key}"),
        params:
            **sweep_params(stage_params.orbit_params, dpi=config["figures"]["dpi"]),
        log:
            job_record("log", ORBITS, SWEEP_POINT_RUN),
        benchmark:
            job_record("benchmark", ORBITS, SWEEP_POINT_RUN)
        resources:
            **sweep_resources("orbits"),

    use rule jitter as sweep_jitter with:
        input:
            orbits=lambda wildcards: sweep_product("orbits", wildcards.key),
        output:
            nc=result(JITTER, SWEEP_POINT_RUN),
        params:
            **sweep_params(stage_params.jitter_params),
        log:
            job_record("log", JITTER, SWEEP_POINT_RUN),
        benchmark:
            job_record("benchmark", JITTER, SWEEP_POINT_RUN)
        resources:
            **sweep_resources("jitter"),

    use rule jitter_noise_only as sweep_jitter_noise_only with:
        input:
            orbits=lambda wildcards: sweep_product("orbits", wildcards.key),
        output:
            nc=result(NOISE_ONLY_JITTER, SWEEP_POINT_RUN),
        params:
            **sweep_params(stage_params.jitter_params),
        log:
            job_record("log", NOISE_ONLY_JITTER, SWEEP_POINT_RUN),
        benchmark:
            job_record("benchmark", NOISE_ONLY_JITTER, SWEEP_POINT_RUN)
        resources:
            **sweep_resources("jitter"),

    use rule measurements as sweep_measurements with:
        input:
            orbits=lambda wildcards: sweep_product("orbits", wildcards.key),
            jitter=lambda wildcards: sweep_product("jitter", wildcards.key, f"{wildcards.mode}_{wildcards.modulation}"),
        output:
            nc=result(MEASUREMENTS, SWEEP_POINT_RUN),
        params:
            **sweep_params(stage_params.measurement_params),
        log:
            job_record("log", MEASUREMENTS, SWEEP_POINT_RUN),
        benchmark:
            job_record("benchmark", MEASUREMENTS, SWEEP_POINT_RUN)
        resources:
            **sweep_resources("measurements"),

    use rule tdi as sweep_tdi with:
        input:
            orbits=lambda wildcards: sweep_product("orbits", wildcards.key),
            measurements=lambda wildcards: sweep_product("measurements", wildcards.key,
                                                         f"{wildcards.mode}_{wildcards.modulation}"),
            catalogue=CATALOGUE_EXTRA,
        output:
            nc=result(TDI, SWEEP_POINT_RUN),
        params:
            **sweep_params(stage_params.tdi_params),
        log:
            job_record("log", TDI, SWEEP_POINT_RUN),
        benchmark:
            job_record("benchmark", TDI, SWEEP_POINT_RUN)
        resources:
            **sweep_resources("tdi"),

    use rule estimate_channel as sweep_estimate with:
        input:
            unpack(sweep_noise_only_input),  # keyed like the jitter it belongs to
            orbits=lambda wildcards: sweep_product("orbits", wildcards.key),
            jitter=lambda wildcards: sweep_product("jitter", wildcards.key, f"{wildcards.mode}_{wildcards.modulation}"),
            measurements=lambda wildcards: sweep_product("measurements", wildcards.key,
                                                         f"{wildcards.mode}_{wildcards.modulation}"),
            tdi=lambda wildcards: sweep_product("tdi", wildcards.key, f"{wildcards.mode}_{wildcards.modulation}"),
            catalogue=CATALOGUE_EXTRA,
        output:
            expand(result(ESTIMATE, SWEEP_POINT_RUN), band=SWEEP_BANDS, allow_missing=True),
        params:
            **sweep_params(stage_params.estimate_params, channels=lambda wildcards: [wildcards.channel],
                           bands=SWEEP_BANDS, dws_bias=0.0),
        log:
            job_record("log", ESTIMATE_JOB, SWEEP_POINT_RUN),
        benchmark:
            job_record("benchmark", ESTIMATE_JOB, SWEEP_POINT_RUN)
        resources:
            **sweep_resources("estimate"),


if SWEEP["enabled"]:

    rule sensitivity:
        input:
            sensitivity_inputs(),
        output:
            **table_report(SENSITIVITY_TABLES, "sensitivity_table"),
            figure=in_report(result(SENSITIVITY_FIGURE), "sensitivity", "Sensitivity", "Residual over the sweep"),
        params:
            **rule_params(stage=stage_params.sensitivity_params(config), entries=sensitivity_entries(),
                          dpi=config["figures"]["dpi"]),
        log:
            job_record("log", "sensitivity"),
        benchmark:
            job_record("benchmark", "sensitivity")
        threads: 1
        resources:
            **job_resources("sensitivity"),
        conda:
            "../envs/tqpipe.yaml"
        script:
            "../scripts/sensitivity.py"
