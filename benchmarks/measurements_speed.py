"""Benchmark of the measurement + TDI stages: one full day, one variant.

Builds the orbit and jitter inputs in memory (not timed), then times
``simulate_measurements`` (all noise sources and TTL of ``config/config.yaml``) and
``run_tdi`` (all channels of the config, clock correction on, modulation reduction and
ranging bias as configured). Prints the wall time of each and the peak resident memory of
the process (``resource.getrusage``; includes the inputs). Targets: <= 2 min, <= 4 GB.
Never part of the test suite.

    .venv/bin/python benchmarks/measurements_speed.py [--days 1] [--mode symmetric] [--modulation off]
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def peak_rss_gb() -> float:
    kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return kb * (1 if sys.platform != "darwin" else 1 / 1024) / 1024 ** 2


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--days", type=float, default=1.0)
    ap.add_argument("--mode", default="symmetric", choices=("symmetric", "single"))
    ap.add_argument("--modulation", default="off", choices=("off", "on"))
    ap.add_argument("--config", default=str(ROOT / "config" / "config.yaml"))
    args = ap.parse_args()

    from tqpipe.physics.closedloop import simulate_jitter
    from tqpipe.config import load_config
    from tqpipe.physics.instrument import simulate_measurements
    from tqpipe.physics.orbits import simulate_orbits
    from tqpipe.physics.orbits import tdi_delays
    from tqpipe.stages import load_tdi_catalogue
    from tqpipe.tdi import TdiSettings, run_tdi

    cfg = load_config(args.config)
    duration, fs = args.days * 86400.0, float(cfg["fs"])
    t0 = time.perf_counter()
    orb = simulate_orbits(duration, fs, cfg["orbit"], cfg["seed"])
    jit = simulate_jitter(orb["psi"], fs, duration, args.mode, args.modulation == "on", cfg["closed_loop"], cfg["seed"])
    t_inputs = time.perf_counter() - t0
    rss_inputs = peak_rss_gb()

    t0 = time.perf_counter()
    meas = simulate_measurements(orb, jit, cfg["noise"], cfg["ttl"], cfg["instrument"], cfg["seed"])
    t_meas = time.perf_counter() - t0
    rss_meas = peak_rss_gb()

    tcfg = cfg["tdi"]
    t0 = time.perf_counter()
    ltt = tdi_delays(orb, meas["time"].values, tcfg["use_ranging_bias"])
    out = run_tdi(meas, ltt, fs, tcfg["channels"], TdiSettings.from_config({**tcfg, "clock_correction": "on"}),
                  catalogue=load_tdi_catalogue(tcfg["catalogue_extra"]))
    t_tdi = time.perf_counter() - t0
    rss = peak_rss_gb()

    n = meas.sizes["time"]
    total = t_meas + t_tdi
    print(f"{args.days:g} day(s) at {fs:g} Hz ({n} samples), variant {args.mode}_{args.modulation}, "
          f"{len(tcfg['channels'])} channels, clock correction on")
    print(f"inputs (orbits + jitter, not counted): {t_inputs:7.1f} s   peak RSS {rss_inputs:.2f} GB")
    print(f"measurements:                          {t_meas:7.1f} s   peak RSS {rss_meas:.2f} GB")
    print(f"TDI ({out.sizes['channel']} channels, corrected + uncorrected): {t_tdi:7.1f} s")
    print(f"measurements + TDI:                    {total:7.1f} s   (target <= 120 s) "
          f"{'OK' if total <= 120 else 'SLOW'}")
    print(f"peak RSS of the process:               {rss:7.2f} GB  (target <= 4 GB) {'OK' if rss <= 4 else 'HIGH'}")


if __name__ == "__main__":
    main()
