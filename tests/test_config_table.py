"""Every bad config value is refused when the DAG is built, naming its dotted key.

Each row: a YAML override deep-merged onto config/config.yaml (exactly like
``--configfile``), the key the message must name, and a fragment of the reason.
``tqpipe.dag.validate.build_config`` is what ``workflow/rules/common.smk`` runs at DAG build; a few
rows are also run through Snakemake itself to show no job starts.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from tqpipe.dag.validate import build_config
from tqpipe.config import ConfigError, deep_merge, load_yaml

ROOT = Path(__file__).resolve().parents[1]

CASES = [
    # --- non-finite numbers (every JSON-schema comparison with NaN is false)
    ("duration: .nan", "duration", "not a finite number"),
    ("duration: .inf", "duration", "not a finite number"),
    ("duration: -.inf", "duration", "not a finite number"),
    ("fs: .nan", "fs", "not a finite number"),
    ("seed: .nan", "seed", "not a finite number"),
    ("closed_loop: {lead_ratio: .nan}", "closed_loop.lead_ratio", "not a finite number"),
    ("noise: {laser: {level: .inf}}", "noise.laser.level", "not a finite number"),
    ("orbit: {perigee_argument: .nan}", "orbit.perigee_argument", "not a finite number"),
    ("orbit: {ranging_bias: {distribution: values, values: {'12': .nan}}}", "orbit.ranging_bias.values.12",
     "not a finite number"),
    ("closed_loop: {inertia_sc: [583.0, .nan, 1125.0]}", "closed_loop.inertia_sc.1", "not a finite number"),
    ("estimation: {bands: {hf: [0.1, .inf], lf: [0.01, 0.1]}}", "estimation.bands.hf.1", "not a finite number"),
    ("instrument: {laser_offsets: {'23': .nan}}", "instrument.laser_offsets.23", "not a finite number"),
    ("closed_loop: {modulation: {phases: {'12': .inf}}}", "closed_loop.modulation.phases.12", "not a finite number"),
    ("requirement: {level: .nan}", "requirement.level", "not a finite number"),
    ("requirement: {convention: strict}", "requirement.convention", "strict"),
    ("figures: {noise_budget: {duration: .inf}}", "figures.noise_budget.duration", "not a finite number"),
    ("sweep: {enabled: true, parameters: [{name: isi, paths: [noise.laser.level], factors: [.nan]}]}",
     "sweep.parameters.0.factors.0", "not a finite number"),
    ("variants: {dws_bias_check: {bias: -.inf}}", "variants.dws_bias_check.bias", "not a finite number"),
    # --- schema bounds
    ("seed: 1180591620717411303424", "seed", "maximum"),  # 2**70 does not fit a netCDF int64
    ("seed: -1", "seed", "minimum"),
    ("orbit: {radius: -1.0}", "orbit.radius", "minimum"),
    ("orbit: {eccentricity: 1.0}", "orbit.eccentricity", "maximum"),
    ("orbit: {eccentricity: 1e-3}", "orbit.eccentricity", "write 1.0e-3"),  # YAML 1.1 string
    ("orbit: {ltt_tolerance: 1.0e-30}", "orbit.ltt_tolerance", "minimum"),
    ("orbit: {colour: blue}", "orbit", "Additional properties"),
    ("tdi: {order: 171}", "tdi.order", "maximum"),
    ("instrument: {laser_oversample: 1000}", "instrument.laser_oversample", "maximum"),
    ("figures: {dpi: 100000}", "figures.dpi", "maximum"),
    ("closed_loop: {computation_delay: 1.5}", "closed_loop.computation_delay", "integer"),
    # --- cross-checks: odd Lagrange orders
    ("tdi: {order: 30}", "tdi.order", "even"),
    ("tdi: {delay_order: 4}", "tdi.delay_order", "even"),
    ("instrument: {delay_order: 2}", "instrument.delay_order", "even"),
    # --- durations: whole samples, filter edges, fit span
    ("duration: 7200.1", "duration", "not a whole number"),
    ("duration: 2.0", "duration", "at least 16"),
    ("duration: 500.0", "duration", "not longer than the filter edges"),
    ("duration: 2400.0", "duration", "band 'lf'"),
    ("estimation: {edge_tolerance: 1.0e-300}", "duration", "filter edges"),
    ("estimation: {edge_tolerance: 1.5}", "estimation.edge_tolerance", "maximum"),
    ("instrument: {anti_aliasing: {stop_band: 3.0}}", "instrument.anti_aliasing", "stop_band"),
    ("instrument: {anti_aliasing: {pass_band: 1.6}}", "instrument.anti_aliasing", "pass_band"),
    ("closed_loop: {transient: 500.1}", "closed_loop.transient", "not a whole number"),
    ("estimation: {smooth_bins: 10000000}", "estimation.smooth_bins", "frequency bins"),
    # --- TDI catalogue names and files
    ("tdi: {channels: [X, Y, Z, NOPE]}", "tdi.channels.3", "not a TDI catalogue entry"),
    ("tdi: {catalogue_extra: [config/missing.yaml]}", "tdi.catalogue_extra.0", "does not exist"),
    ("tdi: {catalogue_extra: [config/ci.yaml]}", "tdi.catalogue_extra.0", "cannot be loaded"),
    # --- frequencies below Nyquist (fs = 5 Hz)
    ("closed_loop: {modulation: {frequency: 3.0}}", "closed_loop.modulation.frequency", "aliases"),
    ("closed_loop: {modulation: {frequency: 2.5}}", "closed_loop.modulation.frequency", "at the Nyquist"),
    ("closed_loop: {crossover_mosa: 4.0}", "closed_loop.crossover_mosa", "Nyquist"),
    ("closed_loop: {correlation_band: [0.1, 4.0]}", "closed_loop.correlation_band.1", "Nyquist"),
    ("closed_loop: {correlation_band: [1.0, 0.1]}", "closed_loop.correlation_band", "low < high"),
    ("estimation: {asd_band: [1.0e-4, 3.0]}", "estimation.asd_band.1", "Nyquist"),
    ("estimation: {asd_band: [1.0, 1.0e-4]}", "estimation.asd_band", "low < high"),
    ("noise: {f_min: 3.0}", "noise.f_min", "Nyquist"),
    ("instrument: {laser_common_below: 10.0}", "instrument.laser_common_below", "Nyquist"),
    ("estimation: {bands: {hf: [0.1, 3.0], lf: [0.01, 0.1]}}", "estimation.bands.hf", "fs/2"),
    # --- closed loop: transient, delay, inertia
    ("closed_loop: {transient: 1.0e+9}", "closed_loop.transient", "only costs memory"),
    ("closed_loop: {computation_delay: 100000}", "closed_loop.computation_delay", "one period"),
    ("closed_loop: {inertia_mosa: 600.0}", "closed_loop.inertia_sc.2", "twice"),
    # --- the DWS readout beyond white noise
    ("closed_loop: {dws: {gain_error: 0.7}}", "closed_loop.dws.gain_error", "maximum"),
    ("closed_loop: {dws: {cross_talk: {'12': 0.1}}}", "closed_loop.dws.cross_talk", "required property"),
    ("closed_loop: {dws: {gain_error: -0.5, cross_talk: 0.5}}", "closed_loop.dws.cross_talk", "pitch from yaw"),
    ("closed_loop: {dws: {enabled: false, corner: 0.1}}", "closed_loop.dws.corner", "sensing noise"),
    ("closed_loop: {dws: {f_min: 3.0}}", "closed_loop.dws.f_min", "Nyquist"),
    ("closed_loop: {dws: {corner: -1.0}}", "closed_loop.dws.corner", "minimum"),
    # --- noise-budget figure
    ("figures: {noise_budget: {duration: 1.0}}", "figures.noise_budget.duration", "too short"),
    ("figures: {noise_budget: {duration: 100000.0}}", "figures.noise_budget.duration", "longer than the run"),
    # --- memory estimated before anything is allocated
    ("duration: 1.0e+12", "duration", "GB"),
    ("fs: 1000.0", "duration", "GB"),
    # --- variant grid
    ("variants: {bands: [mid]}", "variants.bands.0", "not defined under estimation.bands"),
    ("variants: {channels: [C9_99]}", "variants.channels.0", "C9_99"),
    ("variants: {dws_bias_check: {band: mid}}", "variants.dws_bias_check.band", "not in estimation.bands"),
    ("variants: {modes: [sideways]}", "variants.modes.0", "is not one of"),
    # --- Monte Carlo seeds: a count >= 1 or a list of distinct non-negative seeds
    ("monte_carlo: {enabled: true, seeds: 0}", "monte_carlo.seeds", "minimum of 1"),
    ("monte_carlo: {enabled: true, seeds: -4}", "monte_carlo.seeds", "minimum of 1"),
    ("monte_carlo: {enabled: true, seeds: [3, 3]}", "monte_carlo.seeds", "non-unique"),
    ("monte_carlo: {enabled: true, seeds: [3, -1]}", "monte_carlo.seeds.1", "minimum of 0"),
    ("monte_carlo: {enabled: true, seeds: []}", "monte_carlo.seeds", "non-empty"),
    ("monte_carlo: {enabled: true, seeds: ten}", "monte_carlo.seeds", "not of type"),
    ("{seed: 9223372036854775806, monte_carlo: {enabled: true, seeds: 3}}", "monte_carlo.seeds", "int64"),
    # --- second-order TTL and the quadratic estimation model
    ("ttl: {quadratic: {magnitude: -0.1}}", "ttl.quadratic.magnitude", "minimum of 0"),
    ("ttl: {quadratic: {distribution: normal}}", "ttl.quadratic.distribution", "is not one of"),
    ("estimation: {model: cubic}", "estimation.model", "is not one of"),
    ("estimation: {model: quadratic, estimators: [ls, fd]}", "estimation.estimators", "estimation.model"),
    ("estimation: {model: quadratic, estimators: [corrected]}", "estimation.estimators", "errors-in-variables"),
    # --- the subtracting estimator and fd
    ("estimation: {estimators: [ls], subtract_with: fd}", "estimation.subtract_with", "not among estimation.estimators"),
    ("estimation: {subtract_with: lsq}", "estimation.subtract_with", "is not an estimator; known: ls, corrected"),
    ("estimation: {estimators: [ls, mle]}", "estimation.estimators.1", "'mle' is not an estimator"),
    ("sweep: {estimators: [mle]}", "sweep.estimators.0", "'mle' is not an estimator"),
    ("estimation: {estimators: [ls, fd], fd: {band: [1.0e-3, 3.0]}}", "estimation.fd.band", "fs/2"),
    ("{duration: 3600.0, estimation: {estimators: [ls, fd], fd: {band: [1.0e-3, 2.0e-3]}}}", "estimation.fd.band",
     "fewer than estimation.fd.min_cycles"),
    ("estimation: {estimators: [ls, fd], fd: {min_cycles: 0}}", "estimation.fd.min_cycles", "minimum of 0"),
    ("estimation: {estimators: [ls, fd], fd: {joint_channels: [C9_99]}}", "estimation.fd.joint_channels.0",
     "C9_99"),
    ("{estimation: {estimators: [ls, fd], fd: {joint_channels: [C3_12]}}, tdi: {channels: [X, Y, Z, C3_14_r1, "
     "C3_14_r2, C3_14_r3]}}", "estimation.fd.joint_channels.0", "in tdi.channels"),
    ("estimation: {fd: {iterations: 0}}", "estimation.fd.iterations", "minimum"),
    # --- sweep points are checked like the main run
    ("sweep: {enabled: true, parameters: [{name: dur, paths: [duration], values: [7200.5]}]}", "duration",
     "sweep point dur"),
    ("sweep: {enabled: true, parameters: [{name: cd, paths: [closed_loop.computation_delay], values: [1000]}]}",
     "closed_loop.computation_delay", "sweep point cd"),
    # --- data defects: inside the record, named by their list index
    ("instrument: {glitches: [{time: 86395.0, mosa: '12', amplitude: 1.0e-9, duration: 10.0}]}",
     "instrument.glitches[0]", "ends after the record"),
    ("instrument: {glitches: [{time: 10.0, mosa: '14', amplitude: 1.0e-9, duration: 10.0}]}",
     "instrument.glitches.0.mosa", "14"),
    ("instrument: {gaps: [{start: 90000.0, length: 10.0}]}", "instrument.gaps[0].start", "not inside the record"),
    ("instrument: {gaps: [{start: 0.0, length: 50000.0}]}", "instrument.gaps", "at least half the record"),
    # --- the GW signal: a source the chain carries, an estimate it can repeat
    ("gw: {enabled: true, galactic_binary: {frequency: 1.2}}", "gw.galactic_binary.frequency", "pass band"),
    ("gw: {enabled: true, galactic_binary: {frequency: 3.0}}", "gw.galactic_binary.frequency", "Nyquist"),
    ("gw: {enabled: true, galactic_binary: {amplitude: 0.0}}", "gw.galactic_binary.amplitude", "must be > 0"),
    ("gw: {galactic_binary: {latitude: 91.0}}", "gw.galactic_binary.latitude", "maximum of 90"),
    ("gw: {enabled: true, report: {band: mid}}", "gw.report.band", "not in estimation.bands"),
    ("gw: {enabled: true, report: {channel: C9_99}}", "gw.report.channel", "C9_99"),
    ("{gw: {enabled: true}, tdi: {channels: [Y, Z, C3_14_r1, C3_14_r2, C3_14_r3]}}", "tdi.channels", "add X"),
]


def _merged(override: str) -> dict:
    return deep_merge(load_yaml(ROOT / "config" / "config.yaml"), yaml.safe_load(override))


def test_the_table_is_long_enough():
    assert len(CASES) >= 46
    assert len({c[0] for c in CASES}) == len(CASES)


def test_the_shipped_configs_pass(monkeypatch):
    monkeypatch.chdir(ROOT)
    for extra in ("ci.yaml", "sensitivity.yaml", "reliability.yaml", "monte_carlo.yaml", "monte_carlo_paper.yaml",
                  "gw.yaml"):
        build_config(_merged((ROOT / "config" / extra).read_text()))
    build_config(load_yaml(ROOT / "config" / "config.yaml"))


@pytest.mark.parametrize("override, key, fragment", CASES, ids=[c[0][:60] for c in CASES])
def test_bad_value_is_refused_naming_its_key(monkeypatch, override, key, fragment):
    monkeypatch.chdir(ROOT)  # relative catalogue paths, as in the workflow
    with pytest.raises(ConfigError) as info:
        build_config(_merged(override))
    msg = str(info.value)
    assert re.search(rf"invalid config key {re.escape(key)}(:|\s)", msg), msg
    assert fragment in msg, msg


@pytest.mark.parametrize("override, key", [("duration: .nan", "duration"), ("tdi: {order: 30}", "tdi.order"),
                                           ("tdi: {catalogue_extra: [config/missing.yaml]}",
                                            "tdi.catalogue_extra.0")])
def test_snakemake_stops_before_the_first_job(workdir, snakemake, override, key):
    work = workdir("w")
    (work / "bad.yaml").write_text(override + "\n")
    res = snakemake(work, "--cores", "1", "--configfile", "bad.yaml", timeout=300)
    out = res.stdout + res.stderr
    assert res.returncode != 0
    assert f"invalid config key {key}" in out, out[-2000:]
    assert "jobid" not in out.lower() and not (work / "results").exists()
