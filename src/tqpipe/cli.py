"""``tqpipe`` command line: run one stage without Snakemake.

Example::

    tqpipe orbits --config config/config.yaml --out results/orbits.nc

A lisainstrument 2.x file becomes the orbit, jitter and measurement products (docs/lisainstrument.md)::

    tqpipe import lisainstrument sim.h5 --config my.yaml --out results/measurements/single_off.nc

``--config`` may be given several times; later files are deep-merged onto earlier ones,
exactly like Snakemake's ``--configfile``.
"""

from __future__ import annotations

import argparse
import sys

from . import __version__, stages
from .dag import params as stage_params
from .dag.allocator import reuse_freed_memory
from .dag.validate import build_config
from .config import ConfigError, load_config
from .dag.errors import error_line
from .io import DataContractError


def _orbits(args: argparse.Namespace, config: dict) -> None:
    stages.run_orbits(stage_params.orbit_params(config), args.out, figure=args.figure,
                      dpi=config["figures"]["dpi"])


def _jitter(args: argparse.Namespace, config: dict) -> None:
    stages.run_jitter(stage_params.jitter_params(config), args.orbits, args.mode, args.modulation, args.out)


def _measurements(args: argparse.Namespace, config: dict) -> None:
    stages.run_measurements(stage_params.measurement_params(config), args.orbits, args.jitter, args.out)


def _tdi(args: argparse.Namespace, config: dict) -> None:
    stages.run_tdi_stage(stage_params.tdi_params(config), args.orbits, args.measurements, args.out)


STAGES = {
    "orbits": (_orbits, "TianQin orbits, light travel times, opening angles -> orbits.nc",
               {"--out": "results/orbits.nc", "--figure": None}),
    "jitter": (_jitter, "closed-loop pointing jitter and DWS readouts -> jitter/{mode}_{modulation}.nc",
               {"--orbits": "results/orbits.nc", "--mode": "single", "--modulation": "off",
                "--out": "results/jitter/single_off.nc"}),
    "measurements": (_measurements, "noise, TTL and clocks -> measurements/{mode}_{modulation}.nc",
                     {"--orbits": "results/orbits.nc", "--jitter": "results/jitter/single_off.nc",
                      "--out": "results/measurements/single_off.nc"}),
    "tdi": (_tdi, "TDI channels, clock-corrected and not -> tdi/{mode}_{modulation}.nc",
            {"--orbits": "results/orbits.nc", "--measurements": "results/measurements/single_off.nc",
             "--out": "results/tdi/single_off.nc"}),
}


def import_parser() -> argparse.ArgumentParser:
    """``tqpipe import lisainstrument FILE.h5 --out ...``: the three products it writes."""
    p = argparse.ArgumentParser(
        prog="tqpipe import lisainstrument",
        description="Map a lisainstrument 2.x HDF5 file (export_hdf5(..., keep_all=True), no clock noise) "
        "into tqpipe's measurement product and its companion orbit and jitter products "
        "(all three or none). The config's fs and duration must be the file's.")
    p.add_argument("file", help="lisainstrument HDF5 file")
    p.add_argument("--config", action="append", default=[], metavar="YAML",
                   help="config file (repeatable; ttl.magnitude, ttl.drift_epoch, fs, duration)")
    for flag, default in {"--out": "results/measurements/single_off.nc", "--orbits-out": "results/orbits.nc",
                          "--jitter-out": "results/jitter/single_off.nc"}.items():
        p.add_argument(flag, default=default, help=f"(default: {default})")
    return p


def _import(argv: list[str]) -> int:
    args = import_parser().parse_args(argv)
    try:
        config = build_config(load_config(*args.config))
        stages.run_import_lisainstrument(stage_params.import_params(config), args.file,
                                         {"orbits": args.orbits_out, "jitter": args.jitter_out,
                                          "measurements": args.out})
    except (ConfigError, DataContractError, ValueError, OSError) as exc:
        print(error_line("import lisainstrument", exc), file=sys.stderr)
        return 2
    return 0


def _check(argv: list[str]) -> int:
    """``tqpipe check CONFIG...``: the DAG build's validation of the deep-merged files."""
    p = argparse.ArgumentParser(prog="tqpipe check", description=(
        "Validate config files as the workflow's DAG build does: deep-merged in the given order, the "
        "schema with its defaults and every cross-check. To check what `snakemake --configfile X` "
        "runs, give config/config.yaml first: tqpipe check config/config.yaml X"))
    p.add_argument("configs", nargs="+", metavar="CONFIG")
    args = p.parse_args(argv)
    try:
        build_config(load_config(*args.configs))
    except (ConfigError, ValueError, OSError) as exc:
        print(error_line("check", exc), file=sys.stderr)
        return 2
    print(f"tqpipe check: {' + '.join(args.configs)}: valid")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tqpipe",
        description="Run one tqpipe stage without Snakemake. Stages: " + ", ".join(STAGES)
        + ". Also: `tqpipe import lisainstrument FILE.h5 --out FILE` imports a lisainstrument file; "
        "`tqpipe tdi search --links 16 --out FILE` searches second-generation TDI "
        "combinations (virtual photon paths) and writes a catalogue file; "
        "`tqpipe check CONFIG...` validates config files as the workflow does.",
    )
    parser.add_argument("--version", action="version", version=f"tqpipe {__version__}")
    sub = parser.add_subparsers(dest="stage", required=True, metavar="STAGE")
    for name, (_, help_text, outputs) in STAGES.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.add_argument("--config", action="append", default=[], metavar="YAML",
                       help="config file (repeatable; later files are deep-merged onto earlier)")
        for flag, default in outputs.items():
            p.add_argument(flag, default=default, help=f"(default: {default})")
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:2] == ["tdi", "search"]:
        # `tqpipe tdi search ...`: virtual-photon-path search for TDI combinations
        from .tdi.search import main as search_main

        return search_main(argv[2:])
    if argv[:1] == ["check"]:
        return _check(argv[1:])
    if argv[:1] == ["import"]:
        if argv[1:2] != ["lisainstrument"]:
            print("tqpipe import: error: the one importer is 'lisainstrument': "
                  "tqpipe import lisainstrument FILE.h5 [--config YAML] [--out FILE] ...", file=sys.stderr)
            return 2
        return _import(argv[2:])
    args = build_parser().parse_args(argv)
    try:
        reuse_freed_memory()  # as in a workflow job (tqpipe.dag.allocator)
        # the same checks as the workflow's DAG build: a config is valid for both or neither
        config = build_config(load_config(*args.config))
        STAGES[args.stage][0](args, config)
    except (ConfigError, DataContractError, ValueError, OSError) as exc:
        # unwritable --out/--figure, missing folder, disk full: one line, no traceback
        print(error_line(args.stage, exc), file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
