# One-at-a-time parameter sweep (config `sweep:`, tqpipe.study.sweep). A product is keyed by the
# point's label only if the swept parameter can change it; otherwise the main run's file is
# used, so a readout-level sweep reruns no orbits or jitter. Each sweep rule is its main-run
# rule with the point's inputs, outputs, parameters and resources.
if SWEEP_POINTS:

    wildcard_constraints:
        key="|".join(re.escape(k) for k in sorted(SWEEP_POINTS, key=len, reverse=True)),

    use rule orbits as sweep_orbits with:
        output:
            nc=f"{SWEEP_DIR}/{{key}}/orbits.nc",
            figure=in_report(f"{SWEEP_DIR}/{{key}}/orbits.png", "sweep_orbits", "Sensitivity", "Sweep orbits",
                             point="{key}"),
        params:
            code=CODE_HASH,
            stage=lambda wildcards: stage_params.orbit_params(sweep_config(wildcards.key)),
            dpi=config["figures"]["dpi"],
        log:
            f"{LOGS}/sweeps/{SWEEP['name']}/{{key}}/orbits.log",
        benchmark:
            f"{BENCH}/sweeps/{SWEEP['name']}/{{key}}/orbits.tsv"
        resources:
            **sweep_resources("orbits"),

    use rule jitter as sweep_jitter with:
        input:
            orbits=lambda wildcards: sweep_product("orbits", wildcards.key),
        output:
            nc=f"{SWEEP_DIR}/{{key}}/jitter/{{mode}}_{{modulation}}.nc",
        params:
            code=CODE_HASH,
            stage=lambda wildcards: stage_params.jitter_params(sweep_config(wildcards.key)),
        log:
            f"{LOGS}/sweeps/{SWEEP['name']}/{{key}}/jitter/{{mode}}_{{modulation}}.log",
        benchmark:
            f"{BENCH}/sweeps/{SWEEP['name']}/{{key}}/jitter/{{mode}}_{{modulation}}.tsv"
        resources:
            **sweep_resources("jitter"),

    use rule jitter_noise_only as sweep_jitter_noise_only with:
        input:
            orbits=lambda wildcards: sweep_product("orbits", wildcards.key),
        output:
            nc=f"{SWEEP_DIR}/{{key}}/jitter/{{mode}}_noise_only.nc",
        params:
            code=CODE_HASH,
            stage=lambda wildcards: stage_params.jitter_params(sweep_config(wildcards.key)),
        log:
            f"{LOGS}/sweeps/{SWEEP['name']}/{{key}}/jitter/{{mode}}_noise_only.log",
        benchmark:
            f"{BENCH}/sweeps/{SWEEP['name']}/{{key}}/jitter/{{mode}}_noise_only.tsv"
        resources:
            **sweep_resources("jitter"),

    use rule measurements as sweep_measurements with:
        input:
            orbits=lambda wildcards: sweep_product("orbits", wildcards.key),
            jitter=lambda wildcards: sweep_product("jitter", wildcards.key, f"{wildcards.mode}_{wildcards.modulation}"),
        output:
            nc=f"{SWEEP_DIR}/{{key}}/measurements/{{mode}}_{{modulation}}.nc",
        params:
            code=CODE_HASH,
            stage=lambda wildcards: stage_params.measurement_params(sweep_config(wildcards.key)),
        log:
            f"{LOGS}/sweeps/{SWEEP['name']}/{{key}}/measurements/{{mode}}_{{modulation}}.log",
        benchmark:
            f"{BENCH}/sweeps/{SWEEP['name']}/{{key}}/measurements/{{mode}}_{{modulation}}.tsv"
        resources:
            **sweep_resources("measurements"),

    use rule tdi as sweep_tdi with:
        input:
            orbits=lambda wildcards: sweep_product("orbits", wildcards.key),
            measurements=lambda wildcards: sweep_product("measurements", wildcards.key,
                                                         f"{wildcards.mode}_{wildcards.modulation}"),
            catalogue=CATALOGUE_EXTRA,
        output:
            nc=f"{SWEEP_DIR}/{{key}}/tdi/{{mode}}_{{modulation}}.nc",
        params:
            code=CODE_HASH,
            stage=lambda wildcards: stage_params.tdi_params(sweep_config(wildcards.key)),
        log:
            f"{LOGS}/sweeps/{SWEEP['name']}/{{key}}/tdi/{{mode}}_{{modulation}}.log",
        benchmark:
            f"{BENCH}/sweeps/{SWEEP['name']}/{{key}}/tdi/{{mode}}_{{modulation}}.tsv"
        resources:
            **sweep_resources("tdi"),

    use rule estimate as sweep_estimate with:
        input:
            unpack(sweep_noise_only_input),  # keyed like the jitter it belongs to
            orbits=lambda wildcards: sweep_product("orbits", wildcards.key),
            jitter=lambda wildcards: sweep_product("jitter", wildcards.key, f"{wildcards.mode}_{wildcards.modulation}"),
            measurements=lambda wildcards: sweep_product("measurements", wildcards.key,
                                                         f"{wildcards.mode}_{wildcards.modulation}"),
            tdi=lambda wildcards: sweep_product("tdi", wildcards.key, f"{wildcards.mode}_{wildcards.modulation}"),
            catalogue=CATALOGUE_EXTRA,
        output:
            [f"{SWEEP_DIR}/{{key}}/estimates/{{mode}}_{{modulation}}_{{channel}}_{band}.nc" for band in SWEEP_BANDS],
        params:
            code=CODE_HASH,
            stage=lambda wildcards: stage_params.estimate_params(sweep_config(wildcards.key)),
            bands=SWEEP_BANDS,
            dws_bias=0.0,
        log:
            f"{LOGS}/sweeps/{SWEEP['name']}/{{key}}/estimates/{{mode}}_{{modulation}}_{{channel}}.log",
        benchmark:
            f"{BENCH}/sweeps/{SWEEP['name']}/{{key}}/estimates/{{mode}}_{{modulation}}_{{channel}}.tsv"
        resources:
            **sweep_resources("estimate"),


if SWEEP["enabled"]:

    rule sensitivity:
        input:
            sensitivity_inputs(),
        output:
            csv=in_report(f"{RESULTS}/sensitivity.csv", "sensitivity_table", "Tables", table="sensitivity.csv"),
            md=in_report(f"{RESULTS}/sensitivity.md", "sensitivity_table", "Tables", table="sensitivity.md"),
            figure=in_report(f"{RESULTS}/figures/sensitivity.png", "sensitivity", "Sensitivity", "Residual over the sweep"),
        params:
            code=CODE_HASH,  # rerun when the tqpipe source changes (params trigger)
            stage=stage_params.sensitivity_params(config),
            entries=sensitivity_entries(),
            dpi=config["figures"]["dpi"],
        log:
            f"{LOGS}/sensitivity.log",
        benchmark:
            f"{BENCH}/sensitivity.tsv"
        threads: 1
        resources:
            **job_resources("sensitivity"),
        conda:
            "../envs/tqpipe.yaml"
        script:
            "../scripts/sensitivity.py"
