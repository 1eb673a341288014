"""Cross-checks of a validated config that the JSON schema cannot express.

:func:`build_config` is what the workflow runs when the DAG is built (``common.smk``): schema
validation with defaults, the checks below, the variant-grid checks of
:func:`tqpipe.dag.variants.check_variants`, and the same again for every sweep point. Every error is
a :class:`~tqpipe.config.ConfigError` whose message starts ``invalid config key <dotted.key>:``
and says which bound was broken and why it exists (docs/reliability.md lists them all).
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .. import labels
from ..config import ConfigError, validate_config
from ..stages import load_tdi_catalogue
from .resources import peak_memory_mb
from .variants import budget_variants, check_variants, needs_noise_only, sweep_variants

log = logging.getLogger(__name__)

#: relative tolerance for "a whole number of samples" (duration * fs): float noise of a
#: product of two decimal numbers, far below half a sample for any duration < 1e6 s
WHOLE_SAMPLES_RTOL = 1e-9
#: shortest span (in periods of a band's low edge) left for a fit after the filter edges
MIN_FIT_PERIODS = 10.0
#: jobs need at least this many samples (closed-loop stage minimum)
MIN_SAMPLES = 16
#: the slowest loop settles in ~300 s (crossover / integrator_ratio = 5 mHz); a day is ~300x that
MAX_TRANSIENT = 86400.0
#: noise budget: spectra from fmin = 8 / duration up to 1 Hz; at least one decade -> 80 s
MIN_BUDGET_DURATION = 80.0
MIN_BUDGET_SAMPLES = 64


def _err(key: str, text: str) -> ConfigError:
    return ConfigError(f"invalid config key {key}: {text}")


def physical_memory() -> float | None:
    """Bytes of RAM of this machine (None where the OS does not tell)."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return None


def _whole_samples(key: str, seconds: float, fs: float) -> int:
    n = seconds * fs
    if abs(n - round(n)) > WHOLE_SAMPLES_RTOL * max(1.0, abs(n)):
        raise _err(key, f"{seconds!r} s at fs = {fs!r} Hz is {n!r} samples, not a whole number "
                        "(it would be rounded silently); give a multiple of 1/fs")
    return int(round(n))


def _below_nyquist(key: str, f: float, fs: float, inclusive: bool = False) -> None:
    nyq = fs / 2
    if f > nyq or (f == nyq and not inclusive):
        raise _err(key, f"{f!r} Hz is {'above' if f > nyq else 'at'} the Nyquist frequency fs/2 = {nyq!r} Hz: "
                        "a sampled signal at this frequency aliases to a lower one")


def _odd(key: str, order: int) -> None:
    if order % 2 == 0:
        raise _err(key, f"{order} is even; the Lagrange stencils are centred and need an odd order")


def fitted_bands(config: Mapping[str, Any]) -> list[str]:
    """Names of the estimation bands some job of the run fits."""
    names = set(config["variants"]["bands"]) | set(config["sweep"]["bands"] if config["sweep"]["enabled"] else ())
    check = config["variants"]["dws_bias_check"]
    if check["enabled"]:
        names.add(check["band"])
    if config["gw"]["enabled"]:
        names.add(config["gw"]["report"]["band"])
    return sorted(n for n in names if n in config["estimation"]["bands"])


def check_catalogue_files(config: Mapping[str, Any]) -> None:
    """Every ``tdi.catalogue_extra`` entry names a packaged catalogue or a file that exists, and
    is a readable TDI catalogue."""
    from ..tdi import load_catalogue
    from ..tdi.catalogue import PACKAGED_CATALOGUES, catalogue_file

    for k, name in enumerate(config["tdi"]["catalogue_extra"]):
        key = f"tdi.catalogue_extra.{k}"
        path = Path(catalogue_file(name))
        if not path.is_file():
            raise _err(key, f"catalogue file {name!r} does not exist (relative to {Path.cwd()}); the catalogues "
                            f"shipped with tqpipe are named {sorted(PACKAGED_CATALOGUES)}")
        try:
            load_catalogue(extra=[path])
        except (OSError, ValueError, TypeError, KeyError) as exc:
            raise _err(key, f"catalogue file {name!r} cannot be loaded: {exc}") from None


def check_estimator_names(config: Mapping[str, Any]) -> None:
    """``estimation.estimators``, ``estimation.subtract_with`` and ``sweep.estimators`` name
    estimators of the table (:data:`tqpipe.estimation.estimators.REGISTRY`)."""
    from ..estimation.estimators import ESTIMATORS

    named = [(f"estimation.estimators.{k}", m) for k, m in enumerate(config["estimation"]["estimators"])]
    named += [(f"sweep.estimators.{k}", m) for k, m in enumerate(config["sweep"]["estimators"])]
    if config["estimation"]["subtract_with"] is not None:
        named.append(("estimation.subtract_with", config["estimation"]["subtract_with"]))
    for key, name in named:
        if name not in ESTIMATORS:
            raise _err(key, f"{name!r} is not an estimator; known: {', '.join(ESTIMATORS)}")


def check_config(config: Mapping[str, Any]) -> None:
    """Cross-checks of a validated config (defaults filled in); raises ConfigError naming the key."""
    fs = float(config["fs"])
    duration = float(config["duration"])
    n = _whole_samples("duration", duration, fs)
    if n < MIN_SAMPLES:
        raise _err("duration", f"{duration!r} s at fs = {fs!r} Hz is {n} samples; the stages need at least "
                               f"{MIN_SAMPLES}")
    # Lagrange orders: odd (centred stencils)
    for key, order in (("tdi.order", config["tdi"]["order"]), ("tdi.delay_order", config["tdi"]["delay_order"]),
                       ("instrument.delay_order", config["instrument"]["delay_order"])):
        _odd(key, order)
    _check_defects(config["instrument"], duration)
    _check_closed_loop(config["closed_loop"], fs)
    _check_sampled_frequencies(config, fs, n)
    _check_estimation(config, fs, duration)
    _check_tdi_names(config)
    _check_budget(config, fs, duration)
    _check_gw(config, fs)
    check_import(config)
    _check_memory(config)


def _check_gw(config: Mapping[str, Any], fs: float) -> None:
    """With ``gw.enabled``: a source the chain can carry and a TDI product with X in it."""
    gw = config["gw"]
    if not gw["enabled"]:
        return
    gb = gw["galactic_binary"]
    if config["input"]["lisainstrument"] is not None:
        raise _err("gw.enabled", "the signal is added by the measurement stage, which an imported file replaces "
                                 "(and its orbits carry no spacecraft positions)")
    if not gb["amplitude"] > 0:
        raise _err("gw.galactic_binary.amplitude", f"{gb['amplitude']!r}: results/gw.csv fits the signal's "
                                                   "amplitude, so it must be > 0")
    _below_nyquist("gw.galactic_binary.frequency", float(gb["frequency"]), fs)
    pass_band = float(config["instrument"]["anti_aliasing"]["pass_band"])
    if float(gb["frequency"]) > pass_band:
        raise _err("gw.galactic_binary.frequency", f"{gb['frequency']!r} Hz is above the phasemeter's pass band "
                                                   f"(instrument.anti_aliasing.pass_band = {pass_band!r} Hz): the "
                                                   "signal is added after the filter, exact only where it is flat")
    if "X" not in config["tdi"]["channels"]:
        raise _err("tdi.channels", "gw.enabled: results/gw.csv measures the signal in X; add X")


def _check_defects(instrument: Mapping[str, Any], duration: float) -> None:
    """Glitches and gaps inside the record; gaps that leave data to fit."""
    for k, g in enumerate(instrument["glitches"]):
        if g["time"] + g["duration"] > duration:
            raise _err(f"instrument.glitches[{k}]", f"the pulse at {g['time']!r} s lasting {g['duration']!r} s ends "
                                                    f"after the record (duration = {duration!r} s)")
    covered = 0.0
    for k, g in enumerate(instrument["gaps"]):
        if g["start"] >= duration:
            raise _err(f"instrument.gaps[{k}].start", f"{g['start']!r} s is not inside the record "
                                                      f"(duration = {duration!r} s)")
        covered += min(g["length"], duration - g["start"])
    if covered >= 0.5 * duration:
        raise _err("instrument.gaps", f"the gaps cover {covered:g} s of {duration:g} s; at least half the record "
                                      "must remain for the fits")


def _check_closed_loop(cl: Mapping[str, Any], fs: float) -> None:
    """The loop section against the sampling rate."""
    transient = float(cl["transient"])
    if transient > MAX_TRANSIENT:
        raise _err("closed_loop.transient", f"{transient!r} s exceeds {MAX_TRANSIENT:g} s; the slowest loop "
                                            "settles in a few hundred seconds, a longer transient only costs memory")
    _whole_samples("closed_loop.transient", transient, fs)
    f_loop = max(float(cl["crossover_sc"]), float(cl["crossover_mosa"]))
    for key in ("crossover_sc", "crossover_mosa"):
        _below_nyquist(f"closed_loop.{key}", float(cl[key]), fs)
    max_delay = int(math.floor(fs / f_loop))
    if cl["computation_delay"] > max_delay:
        raise _err("closed_loop.computation_delay",
                   f"{cl['computation_delay']} samples ({cl['computation_delay'] / fs:g} s) exceeds one period of "
                   f"the fastest loop crossover ({f_loop:g} Hz): {max_delay} samples. The phase lag there would "
                   "be over 360 deg (no stable loop), and the dense delay state matrix grows as the square")
    inertia = cl["inertia_sc"]
    if float(inertia[2]) <= 2 * float(cl["inertia_mosa"]):
        raise _err("closed_loop.inertia_sc.2", f"yaw inertia {inertia[2]!r} kg m^2 must exceed twice "
                                               f"closed_loop.inertia_mosa = {cl['inertia_mosa']!r} (the satellite "
                                               "includes both MOSAs)")
    _below_nyquist("closed_loop.modulation.frequency", float(cl["modulation"]["frequency"]), fs)
    lo, hi = (float(x) for x in cl["correlation_band"])
    if not lo < hi:
        raise _err("closed_loop.correlation_band", f"[{lo!r}, {hi!r}] Hz needs low < high")
    _below_nyquist("closed_loop.correlation_band.1", hi, fs, inclusive=True)
    _check_dws(cl["dws"], fs)


def _check_dws(dws: Mapping[str, Any], fs: float) -> None:
    """The DWS readout options: a 1/f part needs the sensing noise it colours; its flattening
    frequency is sampled at fs."""
    if float(dws["corner"]) > 0 and not dws["enabled"]:
        raise _err("closed_loop.dws.corner", f"{dws['corner']!r} Hz colours the DWS sensing noise, which is off "
                                             "(closed_loop.dws.enabled: false); set enabled or corner: 0")
    _below_nyquist("closed_loop.dws.f_min", float(dws["f_min"]), fs)

    def per_mosa(key: str) -> dict[str, float]:
        value = dws[key]
        return {m: float(value[m]) for m in value} if isinstance(value, Mapping) else \
            {m: float(value) for m in labels.MOSAS}

    gain, cross = per_mosa("gain_error"), per_mosa("cross_talk")
    for m, c in cross.items():
        if abs(c) >= 1.0 + gain[m]:  # eigenvalues 1 + g ± c of [[1+g, c], [c, 1+g]]
            raise _err("closed_loop.dws.cross_talk", f"MOSA {m}: |{c!r}| >= 1 + gain_error = {1.0 + gain[m]!r}: the "
                                                     "readout can no longer tell pitch from yaw (its 2x2 response is "
                                                     "singular or flips a sign), no loop closes on it")



def _check_sampled_frequencies(config: Mapping[str, Any], fs: float, n: int) -> None:
    """Noise and instrument frequencies that are sampled at fs, and the anti-aliasing filter's length."""
    duration = float(config["duration"])
    _below_nyquist("noise.f_min", float(config["noise"]["f_min"]), fs)
    _below_nyquist("instrument.laser_common_below", float(config["instrument"]["laser_common_below"]), fs)
    from ..physics.phasemeter import design

    try:
        aa = design(fs, int(config["instrument"]["laser_oversample"]), config["instrument"]["anti_aliasing"])
    except ValueError as exc:
        raise _err("instrument.anti_aliasing", str(exc)) from None
    if 2 * aa.half_length >= n:
        raise _err("duration", f"{duration!r} s is shorter than the anti-aliasing filter ({2 * aa.half_length} "
                               "samples lost at the ends)")



def _check_estimation(config: Mapping[str, Any], fs: float, duration: float) -> None:
    """Estimator names, the ASD band, each fit band's settling edges, the subtracting estimator and fd's band."""
    est = config["estimation"]
    if int(est["bound_sensing_scales"]["points"]) % 2 == 0:
        raise _err("estimation.bound_sensing_scales.points", "must be odd, so that s = 1 is a grid point")
    lo, hi = (float(x) for x in est["asd_band"])
    if not lo < hi:
        raise _err("estimation.asd_band", f"[{lo!r}, {hi!r}] Hz needs low < high")
    _below_nyquist("estimation.asd_band.1", hi, fs, inclusive=True)
    # the band-pass edges: each band's settling time (tqpipe.estimation.filter_edge)
    from ..estimation import check_band, filter_edge

    spans = {}
    for name in fitted_bands(config):
        try:
            band = check_band(est["bands"][name], fs, name=f"estimation.bands.{name}")
        except ValueError as exc:
            raise _err(f"estimation.bands.{name}", str(exc)) from None
        edge = filter_edge(fs, band, int(est["filter_order"]), float(est["edge_tolerance"]))
        span = duration - 2 * edge
        if span <= 0:
            raise _err("duration", f"{duration!r} s is not longer than the filter edges discarded at both ends "
                                   f"of band {name!r} (2 x {edge:g} s: the band-pass settling time at "
                                   f"estimation.edge_tolerance = {est['edge_tolerance']!r})")
        need = MIN_FIT_PERIODS / band[0]
        if span < need:
            raise _err("duration", f"{duration!r} s leaves {span!r} s after the filter edges (2 x {edge:g} s) of "
                                   f"band {name!r} ({band[0]!r} Hz low edge), which needs "
                                   f"{MIN_FIT_PERIODS:g} periods = {need!r} s")
        spans[name] = span
    span = min(spans.values(), default=duration)
    n_fit = int(span * fs)
    if est["smooth_bins"] > n_fit // 2:
        raise _err("estimation.smooth_bins", f"{est['smooth_bins']} bins exceed the {n_fit // 2} frequency bins "
                                             "of the fitted span")

    check_estimator_names(config)
    if est["dws_readouts"] == "average" and "iv" in est["estimators"]:
        raise _err("estimation.dws_readouts", "average uses the redundant readout in the regressors, so iv has no "
                                              "independent instrument left; leave iv out of estimation.estimators "
                                              "or use primary")
    if est["subtract_with"] is not None and est["subtract_with"] not in est["estimators"]:
        raise _err("estimation.subtract_with", f"{est['subtract_with']!r} is not among estimation.estimators "
                                               f"{est['estimators']}")
    if est["model"] != "linear":
        from ..estimation import QUADRATIC_ESTIMATORS

        refused = [m for m in est["estimators"] if m not in QUADRATIC_ESTIMATORS]
        if refused:
            raise _err("estimation.estimators", f"{refused} cannot fit estimation.model = {est['model']!r} (supported: "
                                                f"{list(QUADRATIC_ESTIMATORS)}): corrected's and fd's errors-in-variables "
                                                "term comes from a noise-only simulation without the signal the "
                                                "quadratic regressors' errors depend on, and fd's Fisher bound is "
                                                "built for the linear model")
    if "fd" in est["estimators"]:
        from ..estimation import fit_band

        try:
            fit_band(est["fd"]["band"], float(est["fd"]["min_cycles"]), duration, fs, name="estimation.fd.band")
        except ValueError as exc:
            raise _err("estimation.fd.band", str(exc)) from None



def _check_tdi_names(config: Mapping[str, Any]) -> None:
    """TDI channel names against the catalogue, and fd's joint channel families."""
    est = config["estimation"]
    check_catalogue_files(config)
    catalogue = load_tdi_catalogue(config["tdi"]["catalogue_extra"])
    for k, name in enumerate(config["tdi"]["channels"]):
        if name not in catalogue:
            raise _err(f"tdi.channels.{k}", f"{name!r} is not a TDI catalogue entry "
                                            f"(known: {', '.join(sorted(catalogue)[:12])}, ...)")
    if "fd" in est["estimators"]:
        from ..study.channel import channel_rotations

        for k, family in enumerate(est["fd"]["joint_channels"]):
            try:
                missing = [r for r in channel_rotations(family, catalogue) if r not in config["tdi"]["channels"]]
            except ValueError as exc:
                raise _err(f"estimation.fd.joint_channels.{k}", str(exc)) from None
            if missing:
                raise _err(f"estimation.fd.joint_channels.{k}", f"{family!r} needs {missing} in tdi.channels")



def _check_budget(config: Mapping[str, Any], fs: float, duration: float) -> None:
    """The noise-budget figure's duration."""
    nb = config["figures"]["noise_budget"]
    b_dur = float(nb["duration"])
    n_b = _whole_samples("figures.noise_budget.duration", b_dur, fs)
    if b_dur < MIN_BUDGET_DURATION or n_b < MIN_BUDGET_SAMPLES:
        raise _err("figures.noise_budget.duration",
                   f"{b_dur!r} s is too short: the budget spectra start at 8/duration and end at 1 Hz (one decade "
                   f"needs >= {MIN_BUDGET_DURATION:g} s) and need >= {MIN_BUDGET_SAMPLES} samples")
    if budget_variants(config) and b_dur > duration:
        raise _err("figures.noise_budget.duration", f"{b_dur!r} s is longer than the run (duration = {duration!r} s); "
                                                    "the budget reuses the run's orbits and jitter")


def _check_memory(config: Mapping[str, Any]) -> None:
    """The largest jobs (an estimate, the closed loop) against this machine's memory, before anything
    is allocated, by the measured memory model of :func:`tqpipe.dag.resources.peak_memory_mb`."""
    ram = physical_memory()
    if ram is None:
        return
    stages = (("estimate", "duration"), ("jitter", "closed_loop.transient"))
    if config["gw"]["enabled"]:
        stages += (("gw", "gw.enabled"),)
    for stage, key in stages:
        need = peak_memory_mb(stage, config) * 1e6
        if need > ram:
            raise _err(key, f"the largest job would need about {need / 1e9:.3g} GB (estimated from measured "
                            f"peak memory), more than this machine's {ram / 1e9:.3g} GB")


def check_import(config: Mapping[str, Any]) -> None:
    """What a run on an imported lisainstrument file (``input.lisainstrument``) cannot do, named by key."""
    source = config["input"]["lisainstrument"]
    if source is None:
        return
    if not Path(source).is_file():
        raise _err("input.lisainstrument", f"{source!r} is not a file (relative to {Path.cwd()})")
    _check_lisainstrument_file(source, float(config["fs"]), float(config["duration"]))
    for key in ("glitches", "gaps"):
        if config["instrument"][key]:
            raise _err(f"instrument.{key}", "is applied by the measurement stage, which an imported file replaces; "
                                            "leave it empty")
    variants = config["variants"]
    for key in ("modes", "modulations"):
        if len(variants[key]) != 1:
            raise _err(f"variants.{key}", f"{variants[key]!r}: an imported file is one variant (give one value; "
                                          "it only names the products)")
    if needs_noise_only(config):
        raise _err("estimation.estimators", "corrected and fd's errors-in-variables term need tqpipe's noise-only "
                                            "loop simulation, which an imported file does not have")
    if config["ttl"]["quadratic"]["enabled"]:
        raise _err("ttl.quadratic.enabled", "an imported file carries its own TTL; tqpipe cannot add second-order "
                                            "TTL to it")
    if config["tdi"]["clock_correction"] == "on":
        raise _err("tdi.clock_correction", "'on' needs the clock-correction inputs, which the importer does not map "
                                           "(use 'off' or 'auto')")
    for key in ("sweep", "monte_carlo"):
        if config[key]["enabled"]:
            raise _err(f"{key}.enabled", "not available on an imported file (they rerun tqpipe's simulation)")


def _check_lisainstrument_file(source: str, fs: float, duration: float) -> None:
    """Open the file as the import will (format, datasets, metadata, what the importer refuses)
    and compare its sampling with the config, so a bad file stops the run before the first job."""
    from ..interop.lisainstrument import LisaFile
    from ..io import DataContractError

    try:
        with LisaFile(source) as lisa:
            lisa.refuse_unsupported()
            dt, size = float(lisa.meta["dt"]), int(lisa.meta["size"])
    except DataContractError as exc:
        raise _err("input.lisainstrument", str(exc)) from None
    for key, want, got in (("fs", fs, 1.0 / dt), ("duration", duration, size * dt)):
        if not math.isclose(got, want, rel_tol=1e-9):
            raise _err(key, f"{want!r} does not match input.lisainstrument ({size} samples at {1.0 / dt:g} Hz, "
                            f"{size * dt:g} s): set fs and duration to the file's")


def build_config(config: Mapping[str, Any]) -> dict:
    """Validate ``config`` (schema and defaults), cross-check it and every sweep point.

    What the workflow runs when the DAG is built: any bad value stops the run before the first
    job. Returns the validated config."""
    from ..study import sweep

    cfg = validate_config(config)
    check_config(cfg)
    check_variants(cfg)
    if cfg["monte_carlo"]["enabled"]:
        from ..study.monte_carlo import seeds

        seeds(cfg)  # derived seeds fit an int64; names monte_carlo.seeds
    if cfg["sweep"]["enabled"]:
        sweep_variants(cfg)
        for label, point in sweep.points(cfg).items():
            try:
                check_config(sweep.point_config(cfg, point))
            except ConfigError as exc:
                raise ConfigError(f"sweep point {label}: {exc}") from None
    log.debug("config checked: %d samples, %d sweep point(s)", round(cfg["duration"] * cfg["fs"]),
              len(sweep.points(cfg)) if cfg["sweep"]["enabled"] else 0)
    return cfg
