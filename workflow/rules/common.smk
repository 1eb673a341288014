# Helpers shared by the rules. The config is validated (and defaults filled in from
# workflow/schemas/config.schema.yaml) and cross-checked here, when the DAG is built: an
# invalid value stops the run before any job starts, naming the key.
import os
import re
import sys
from pathlib import Path

from tqpipe.dag.validate import build_config
from tqpipe.study import monte_carlo, sweep
from tqpipe.stages import monte_carlo as monte_carlo_stage, report as report_stage
from tqpipe.dag import params as stage_params, variants
from tqpipe.provenance import source_hash
from tqpipe.tdi.catalogue import PACKAGED_CATALOGUES
from tqpipe.dag import resources as job_model


# schema + defaults, cross-checks, variant grid and every sweep point (tqpipe.dag.validate)
_validated = build_config(config)
config.clear()
config.update(_validated)

# a lisainstrument file replaces the orbit, jitter and measurement rules (import.smk)
IMPORTED = config["input"]["lisainstrument"]
# hash of the library source: a parameter of every rule, so editing tqpipe reruns them
CODE_HASH = source_hash()
# user TDI catalogue files: inputs of the rules that read them, so that an edit reruns them. A
# catalogue shipped with tqpipe (named, e.g. tdi_search_16) is not: it is in CODE_HASH already.
CATALOGUE_EXTRA = [c for c in config["tdi"]["catalogue_extra"] if c not in PACKAGED_CATALOGUES]


# ---- paths. Every run lays its products out alike below its folder: results/ for the main
# run, results/monte_carlo/seed{seed}/ for a Monte Carlo seed, results/sweeps/{name}/{key}/
# for a sweep point; its jobs' logs and benchmarks mirror that folder below logs/ and
# benchmarks/out/. The constants are products relative to a run's folder (wildcards left open).
RESULTS = "results"
LOGS = "logs"
BENCH = "benchmarks/out"

if workflow.is_main_process:
    # a product that no longer opens, fails an HDF5 checksum or its recorded SHA-256 (truncated,
    # overwritten, bit-flipped) is removed before the DAG is built, so that it and everything
    # downstream are made again instead of failing their consumers (tqpipe.io.remove_corrupt_products;
    # products unchanged since their last check are not read again)
    from tqpipe.io import remove_corrupt_products

    for _path, _why in remove_corrupt_products(RESULTS, seen=".snakemake/tqpipe/verified.json"):
        print(f"tqpipe: {_path} is corrupt ({_why}); removed, it will be made again", file=sys.stderr)

ORBITS = "orbits.nc"
ORBITS_FIGURE = "figures/orbits.png"
JITTER = "jitter/{mode}_{modulation}.nc"
# the DWS sensing noise alone through the loop of a mode (jitter_noise_only)
NOISE_ONLY_JITTER = "jitter/{mode}_noise_only.nc"
MEASUREMENTS = "measurements/{mode}_{modulation}.nc"
TDI = "tdi/{mode}_{modulation}.nc"
ESTIMATE = "estimates/{mode}_{modulation}_{channel}_{band}.nc"
# the estimate job of one channel (outside the grid, DWS-bias check, sweep point): every band
ESTIMATE_JOB = "estimates/{mode}_{modulation}_{channel}"
# the estimate job of a whole variant (every null channel of the grid, one after the other)
VARIANT_ESTIMATE_JOB = "estimates/{mode}_{modulation}"
BUDGET = "budget/{mode}_{modulation}.nc"
NOISE_BUDGET_FIGURE = "figures/noise_budget_{mode}_{modulation}.png"

# a Monte Carlo seed's folder (below results/, logs/ and benchmarks/out/)
MC_SEED_RUN = "monte_carlo/seed{seed}"


def result(product, run=""):
    """Path of ``product`` (relative to a run's folder) in the main run, or in the run folder
    ``run`` (:data:`MC_SEED_RUN`, :data:`SWEEP_POINT_RUN`)."""
    return "/".join(part for part in (RESULTS, run, product) if part)


def variant_product(product, variant, run=""):
    """``product`` (a path with ``{mode}`` and ``{modulation}``) of the variant ``{mode}_{modulation}``."""
    mode, modulation = variant.split("_", 1)
    return expand(result(product, run), mode=mode, modulation=modulation, allow_missing=True)[0]


def estimate_file(stem, run=""):
    """Path of the estimate ``{mode}_{modulation}_{channel}_{band}[_dwsbias]`` named by ``stem``."""
    return result(f"estimates/{stem}.nc", run)


#: the folder and suffix of each kind of job record
JOB_RECORDS = {"log": (LOGS, ".log"), "benchmark": (BENCH, ".tsv")}


def job_record(kind, job, run=""):
    """Path of the ``log:`` (``kind="log"``: logs/...log) or ``benchmark:`` (``kind="benchmark"``:
    benchmarks/out/...tsv) of the job ``job`` of the main run or of the run folder ``run``.
    ``job`` is a name (it may hold the rule's wildcards) or, for a job that writes one product,
    that product's path: the records are named after it, without ``.nc``."""
    folder, suffix = JOB_RECORDS[kind]
    name = job.removesuffix(".nc")
    return "/".join(part for part in (folder, run, name) if part) + suffix


def rule_params(**params):
    """``params:`` of a rule: ``code``, the hash of the tqpipe source (Snakemake's params trigger
    reruns the rule when the library changes), then ``params``."""
    return {"code": CODE_HASH, **params}


onstart:
    # one run per results folder (tqpipe.dag.runlock: a flock the kernel drops when the run dies,
    # so kill -9 needs no --unlock); a second run is refused here, before any job
    from tqpipe.io import remove_stale_temporaries
    from tqpipe.dag.runlock import RunLocked, acquire

    try:
        acquire(RESULTS)
    except RunLocked as exc:
        print(f"tqpipe: error: {exc}", file=sys.stderr, flush=True)
        os._exit(1)  # at once: this run must not touch the holder's files, nor clean up after itself
    # only the lock holder gets here: a kill -9 during a write leaves a .{name}.XXXXXXXX.tmp
    # beside the product; no job of this run has started, so every such file is stale
    remove_stale_temporaries(RESULTS)


MODES = config["variants"]["modes"]
MODULATIONS = config["variants"]["modulations"]
# {mode}_{modulation}; expand() over the same two lists gives every path in this order
VARIANTS = expand("{mode}_{modulation}", mode=MODES, modulation=MODULATIONS)

CHANNELS = config["variants"]["channels"]
BANDS = config["variants"]["bands"]
BIAS_CHECK = config["variants"]["dws_bias_check"]
BIAS_SUFFIX = "_dwsbias"
# the DWS-bias re-estimate of one band (estimate_dwsbias)
DWSBIAS_ESTIMATE = f"estimates/{{mode}}_{{modulation}}_{{channel}}_{{band}}{BIAS_SUFFIX}.nc"
# bands each estimate job fits: the grid's, plus the band of the DWS-bias reference
ESTIMATE_BANDS = sorted(set(BANDS) | ({BIAS_CHECK["band"]} if BIAS_CHECK["enabled"] else set()))

wildcard_constraints:
    mode="|".join(variants.MODES),
    modulation="|".join(variants.MODULATIONS),
    # channel names are escaped: a catalogue name may hold regex characters
    channel="|".join(re.escape(c) for c in sorted(set(CHANNELS) | {BIAS_CHECK["channel"]}, key=len, reverse=True)),
    band="|".join(sorted(config["estimation"]["bands"], key=len, reverse=True)),


def estimate_outputs():
    """Every estimate of the variant grid, plus the DWS-bias check and its reference."""
    out = expand(result(ESTIMATE), mode=MODES, modulation=MODULATIONS, channel=CHANNELS, band=BANDS)
    if BIAS_CHECK["enabled"]:
        reference = {w: BIAS_CHECK[w] for w in ("mode", "modulation", "channel", "band")}
        out += expand([result(ESTIMATE), result(DWSBIAS_ESTIMATE)], **reference)
    return sorted(set(out))


def grid_estimates(pattern):
    """``pattern`` (with {channel} and {band}) for every null channel of the grid and every band an
    estimate job fits, channel by channel: the order the estimate script pairs them in."""
    return [path for channel in CHANNELS for path in expand(pattern, channel=channel, band=ESTIMATE_BANDS,
                                                              allow_missing=True)]


def noise_only_input(path):
    """``{"noise_only": path}`` unless the run imports a lisainstrument file (variants.estimate_reads_noise_only):
    every estimate's errors-in-variables prediction reads it, as do corrected and fd's EIV correction."""
    return {"noise_only": path} if variants.estimate_reads_noise_only(config) else {}


def jitter_figure_inputs(wildcards=None):
    """Jitter files the jitter figures read, keyed by variant."""
    return {v: variant_product(JITTER, v) for v in VARIANTS}


def jitter_figure_outputs():
    """ASD figure per variant; the time-domain figure when both modes run."""
    out = {f"asd_{v}": result(f"figures/jitter_asd_{v}.png") for v in VARIANTS}
    if {"symmetric", "single"} <= set(MODES) and "off" in MODULATIONS:
        out["timedomain"] = result("figures/jitter_timedomain.png")
    return out


def estimate_stems():
    return [Path(p).stem for p in estimate_outputs()]


#: tables of the report stage, by output name
REPORT_TABLES = {"summary": "summary.csv", "feasibility": "feasibility.csv", "allocation": "allocation.csv",
                 "claims": "claims.md"}
#: tables of the sensitivity and Monte Carlo summaries (their Markdown is appended to claims.md)
SENSITIVITY_TABLES = {"csv": "sensitivity.csv", "md": "sensitivity.md"}
SENSITIVITY_FIGURE = "figures/sensitivity.png"
MC_TABLES = {"csv": "monte_carlo.csv", "pulls": "monte_carlo_pulls.csv", "md": "monte_carlo.md"}


def report_inputs(wildcards=None):
    out = {stem: estimate_file(stem) for stem in estimate_stems()}
    if config["sweep"]["enabled"]:  # claims.md gets the sensitivity section
        out["sensitivity_md"] = result(SENSITIVITY_TABLES["md"])
    if config["monte_carlo"]["enabled"]:  # ... and the claims over seeds
        out["monte_carlo_md"] = result(MC_TABLES["md"])
    return out


def report_figure_paths():
    """Figures the report stage draws, by name (tqpipe.stages.report.residual_figures)."""
    layout = report_stage.residual_figures(estimate_stems(), config["figures"]["channel_comparisons"],
                                     config["estimation"]["estimators"])
    return {name: result(f"figures/{name}.png") for name in layout}


def report_figures(paths=None):
    """``paths`` (name -> figure; default :func:`report_figure_paths`) flagged for the HTML
    report, captioned per figure name."""
    paths = report_figure_paths() if paths is None else paths
    return {name: in_report(path, *report_figure_caption(name), **estimate_labels(name))
            for name, path in paths.items()}


def estimate_figure_groups():
    """Estimate stems by variant (``{mode}_{modulation}``): one ``estimate_figures_{variant}``
    job draws the figures of each estimate of its variant (tqpipe.stages.report.estimate_figures)."""
    from tqpipe.study.keys import Key

    params, groups = report_params(), {}
    for stem in estimate_stems():
        k = Key.parse(stem, params["channels"], params["bands"])
        groups.setdefault(f"{k.mode}_{k.modulation}", []).append(stem)
    return groups


def estimate_figure_params():
    """What the per-estimate figures read of the report's params (the stems' channels and bands):
    a change to the allocation or the comparisons reruns the report, not these figures."""
    return {k: report_params()[k] for k in ("channels", "bands")}


def estimate_figure_paths(stems):
    """The figures of the estimates ``stems``, by name."""
    return {name: result(f"figures/{name}.png") for name in report_stage.estimate_figures(stems)}


def report_params():
    channels = sorted(set(CHANNELS) | ({BIAS_CHECK["channel"]} if BIAS_CHECK["enabled"] else set()))
    bands = sorted(set(BANDS) | ({BIAS_CHECK["band"]} if BIAS_CHECK["enabled"] else set()))
    return {"duration": config["duration"], "fs": config["fs"], "channels": channels, "bands": bands,
            "channel_comparisons": config["figures"]["channel_comparisons"],
            "estimators": config["estimation"]["estimators"],
            "requirement_convention": config["requirement"]["convention"],
            "allocation": {"dws_asd": config["closed_loop"]["dws"]["asd"],
                           "magnification": config["closed_loop"]["dws"]["magnification"],
                           "magnitude": config["ttl"]["magnitude"], "days": config["requirement"]["allocation_days"]}}


def table_report(tables, caption=None):
    """``tables`` (output name -> product) flagged for the report under Tables, captioned ``caption``
    (default: one caption per output name)."""
    return {name: in_report(result(product), caption or name, "Tables", table=product)
            for name, product in tables.items()}


# ---- GW signal through the chain (config `gw:`, tqpipe.physics.gw, tqpipe.study.gw; rule in gw.smk)
GW = config["gw"]
GW_TABLE = "gw.csv"
GW_VARIANT = f"{GW['report']['mode']}_{GW['report']['modulation']}"


def gw_inputs(wildcards=None):
    """The products of the variant gw.report that results/gw.csv compares with and without the signal."""
    out = {"orbits": result(ORBITS), "jitter": variant_product(JITTER, GW_VARIANT),
           "measurements": variant_product(MEASUREMENTS, GW_VARIANT), "tdi": variant_product(TDI, GW_VARIANT)}
    out |= noise_only_input(expand(result(NOISE_ONLY_JITTER), mode=GW["report"]["mode"])[0])
    return out


def gw_outputs():
    return [result(GW_TABLE)] if GW["enabled"] else []


def all_outputs():
    """Final targets of the default run."""
    # an imported file has no simulated orbits or closed loop to draw
    return [
        result(ORBITS),
        *([] if IMPORTED else [result(ORBITS_FIGURE)]),
        *expand(result(JITTER), mode=MODES, modulation=MODULATIONS),
        *([] if IMPORTED else jitter_figure_outputs().values()),
        *expand(result(TDI), mode=MODES, modulation=MODULATIONS),
        *estimate_outputs(),
        *(result(t) for t in REPORT_TABLES.values()),
        *report_figure_paths().values(),
        *(p for stems in estimate_figure_groups().values() for p in estimate_figure_paths(stems).values()),
        *(variant_product(NOISE_BUDGET_FIGURE, v) for v in variants.budget_variants(config)),
        *gw_outputs(),
    ]


# ---- one-at-a-time parameter sweep (config `sweep:`, tqpipe.study.sweep; rules in sweep.smk)
SWEEP = config["sweep"]
SWEEP_POINTS = sweep.points(config) if SWEEP["enabled"] else {}
SWEEP_VARIANTS = variants.sweep_variants(config) if SWEEP["enabled"] else {"estimates": [], "bands": []}
SWEEP_BANDS = SWEEP_VARIANTS["bands"]


def sweep_point_run(key):
    """The folder of the sweep point ``key`` (below results/, logs/ and benchmarks/out/)."""
    return f"sweeps/{SWEEP['name']}/{key}"


SWEEP_POINT_RUN = sweep_point_run("{key}")
_sweep_configs = {}


def sweep_config(key):
    """Validated config of a point (cached: the DAG asks for it once per job)."""
    if key not in _sweep_configs:
        _sweep_configs[key] = sweep.point_config(config, SWEEP_POINTS[key])
    return _sweep_configs[key]


#: folder of each stage's products in a run's folder (the orbits are one file, ORBITS)
STAGE_FOLDERS = {"jitter": "jitter", "measurements": "measurements", "tdi": "tdi", "estimate": "estimates"}


def sweep_product(stage, key, name=""):
    """Path of the ``stage`` product that a job with point ``key`` reads (main run if unaffected)."""
    k = sweep.upstream_key(SWEEP_POINTS, key, stage)
    product = ORBITS if stage == "orbits" else f"{STAGE_FOLDERS[stage]}/{name}.nc"
    return result(product, "" if k == sweep.BASE else sweep_point_run(k))


def sweep_params(stage, **params):
    """:func:`rule_params` of a sweep point's job: ``stage`` (a tqpipe.dag.params function) of the point's config."""
    return rule_params(stage=lambda wildcards: stage(sweep_config(wildcards.key)), **params)


def sweep_noise_only_input(wildcards):
    """The noise-only jitter of a sweep estimate (keyed like its jitter): every estimate reads it
    (variants.estimate_reads_noise_only)."""
    if not variants.estimate_reads_noise_only(sweep_config(wildcards.key)):
        return {}
    return {"noise_only": sweep_product("jitter", wildcards.key, f"{wildcards.mode}_noise_only")}


def sweep_estimate_stems():
    return [f"{m}_{mod}_{c}_{b}" for m, mod, c in SWEEP_VARIANTS["estimates"] for b in SWEEP_BANDS]


def sensitivity_entries():
    """(point label, estimate stem) of every estimate of every point, the baseline first."""
    return [(label, stem) for label in [sweep.BASE, *SWEEP_POINTS] for stem in sweep_estimate_stems()]


def sensitivity_inputs(wildcards=None):
    """Paths of ``sensitivity_entries`` in the same order; the baseline's from the main run."""
    return [estimate_file(stem) if label == sweep.BASE else sweep_product("estimate", label, stem)
            for label, stem in sensitivity_entries()]


def sensitivity_outputs():
    return [*(result(t) for t in SENSITIVITY_TABLES.values()), result(SENSITIVITY_FIGURE)] if SWEEP["enabled"] else []


def job_resources(stage, tasks=1):
    """``resources:`` of a main-run job (memory MB, runtime min), computed from the run's
    duration by ``tqpipe.dag.resources`` (``tasks``: done one after the other in the job). Each
    job also has ``threads`` 1, so Snakemake sets the BLAS/OpenMP thread variables of the job to
    1 and ``--cores`` jobs run side by side without oversubscribing the cores."""
    return job_model.job_resources(stage, config, tasks)


def sweep_resources(stage):
    """As :func:`job_resources` for a sweep point's job: its duration may differ."""
    return job_model.rule_resources(stage, sweep_config)


# ---- Monte Carlo over seeds (config `monte_carlo:`, tqpipe.study.monte_carlo; rules in monte_carlo.smk)
MC = config["monte_carlo"]
MC_SEEDS = monte_carlo.seeds(config) if MC["enabled"] else []
_mc_configs = {}


def mc_config(seed):
    """Config of one Monte Carlo seed (cached: the DAG asks for it once per job)."""
    seed = int(seed)
    if seed not in _mc_configs:
        _mc_configs[seed] = monte_carlo.seed_config(config, seed)
    return _mc_configs[seed]


def mc_params(stage, **params):
    """:func:`rule_params` of a Monte Carlo seed's job: ``stage`` (a tqpipe.dag.params function) of the seed's config."""
    return rule_params(stage=lambda wildcards: stage(mc_config(wildcards.seed)), **params)


def mc_entries():
    """(seed, estimate stem) of every estimate of every seed: the run's grid and DWS-bias check."""
    return [(seed, stem) for seed in MC_SEEDS for stem in estimate_stems()]


def mc_inputs(wildcards=None):
    """Paths of ``mc_entries`` in the same order."""
    return [estimate_file(stem, MC_SEED_RUN.format(seed=seed)) for seed, stem in mc_entries()]


def mc_figures():
    """Residual median and 5-95 % band over seeds, one figure per estimate of the grid."""
    stems = expand("{variant}_{channel}_{band}", variant=VARIANTS, channel=CHANNELS, band=BANDS)
    return {f"monte_carlo_residual_{s}": result(f"figures/monte_carlo_residual_{s}.png") for s in stems}


def mc_outputs():
    return [*(result(t) for t in MC_TABLES.values()), *mc_figures().values()] if MC["enabled"] else []


# ---- the HTML report (`snakemake --report results/report.html`): every figure and table of
# the run is flagged with report(), a caption under workflow/report/ and its stage's category
REPORT_CAPTIONS = "../report"  # relative to workflow/rules/, where the rules are parsed

#: report-stage figure name (full match) -> caption, category, subcategory; first match wins
REPORT_FIGURE_CAPTIONS = [
    ("residual_symmetric_C3_12_hf", "residual_doubleRes", "Residuals", "Paper figures"),
    ("residual_single_hf_vs_lf", "residual_singleRes", "Residuals", "Paper figures"),
    ("residual_C3_12_vs_C3_14", "residual_C312C314", "Residuals", "Paper figures"),
    ("residual_modulation", "residual_modulation", "Residuals", "Paper figures"),
    ("residual_16_link", "residual_16_link", "Residuals", "Paper figures"),
    ("estimator_comparison", "estimator_comparison", "Estimators", None),
    ("condition_numbers", "condition_numbers", "Coefficients", "All estimates"),
    ("feasibility_map", "feasibility_map", "Feasibility", None),
    ("allocation_map", "allocation_map", "Feasibility", None),
    ("coefficients_.+", "coefficients", "Coefficients", "Per estimate"),
    ("residual_.+", "residual_estimate", "Residuals", "Per estimate"),
]


def in_report(path, caption, category, subcategory=None, **labels):
    """``path`` flagged for the HTML report with the caption ``workflow/report/{caption}.rst``."""
    return report(path, caption=f"{REPORT_CAPTIONS}/{caption}.rst", category=category,
                  subcategory=subcategory, labels=labels or None)


def report_figure_caption(name):
    """(caption, category, subcategory) of a report-stage figure, from its name."""
    if name in config["figures"]["channel_comparisons"]:
        return "channel_comparison", "Residuals", "Channel comparisons"
    for pattern, *entry in REPORT_FIGURE_CAPTIONS:
        if re.fullmatch(pattern, name):
            return tuple(entry)
    raise ValueError(f"no report caption for the figure {name!r}: add it to REPORT_FIGURE_CAPTIONS")


def estimate_labels(name):
    """Report labels of a figure of one estimate (``residual_{stem}``, ``coefficients_{stem}``,
    ``monte_carlo_residual_{stem}``): its mode, modulation, channel, band, DWS bias; else the name."""
    from tqpipe.study.keys import Key

    params = report_params()
    for prefix in ("monte_carlo_residual_", "residual_", "coefficients_"):
        if name.startswith(prefix):
            try:
                k = Key.parse(name[len(prefix):], params["channels"], params["bands"])
            except ValueError:  # a composite figure whose name starts like one
                break
            return {"mode": k.mode, "modulation": k.modulation, "channel": k.channel, "band": k.band,
                    "dws_bias": "yes" if k.bias else "no"}
    return {"figure": name}


def jitter_figure_report():
    """The jitter figures flagged for the report (variant labels)."""
    return {name: in_report(path, "jitter_timedomain", "Jitter", "Time domain", figure="time domain")
            if name == "timedomain" else in_report(path, "jitter_asd", "Jitter", "Spectra", variant=name[len("asd_"):])
            for name, path in jitter_figure_outputs().items()}


def mc_figure_report():
    """The Monte Carlo residual figures flagged for the report (estimate labels)."""
    return {name: in_report(path, "monte_carlo_residual", "Monte Carlo", "Residual over seeds",
                            **estimate_labels(name))
            for name, path in mc_figures().items()}
