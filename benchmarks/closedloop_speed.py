"""Benchmark of the closed-loop simulator: one satellite-day at 5 Hz.

Prints the time of the numba kernel for one satellite-day (target < 5 s), the time of the
whole stage (three satellites, noise generation, margins and attributes), and the time of
scipy ``dlsim`` on the same LTI closed loop measured in the same run, with the ratio.
Never part of the test suite.

    .venv/bin/python benchmarks/closedloop_speed.py [--days 1] [--fs 5]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from scipy import signal

from tqpipe.physics import closedloop as cl
from tqpipe import labels
from tqpipe.config import validate_config

#: the validated closed_loop section (schema defaults)
CFG = validate_config({})["closed_loop"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--days", type=float, default=1.0)
    ap.add_argument("--fs", type=float, default=5.0)
    ap.add_argument("--mode", default="single", choices=cl.MODES)
    ap.add_argument("--skip-dlsim", action="store_true")
    args = ap.parse_args()
    fs, dur, mode = args.fs, args.days * 86400.0, args.mode
    n = int(round(dur * fs))
    rng = np.random.default_rng(0)
    w = rng.standard_normal((4, n)) * 1e-7 * math.sqrt(fs / 2)
    nd = rng.standard_normal((4, n)) * 3.3e-11 * math.sqrt(fs / 2)

    t0 = time.perf_counter()
    cl.simulate_satellite(mode, CFG, fs, w[:, :100], nd[:, :100], math.pi / 6, -math.pi / 6)
    t_warm = time.perf_counter() - t0
    t0 = time.perf_counter()
    pos, _ = cl.simulate_satellite(mode, CFG, fs, w, nd, math.pi / 6, -math.pi / 6)
    t_kernel = time.perf_counter() - t0
    print(f"numba simulator, one satellite-day ({n} samples, {mode}): {t_kernel:.3f} s "
          f"(first call incl. JIT/cache load {t_warm:.2f} s)  target < 5 s: {'PASS' if t_kernel < 5 else 'FAIL'}")

    t = np.arange(n) / fs
    sign = np.array([1.0 if labels.is_left(m) else -1.0 for m in labels.MOSAS])
    psi = sign[:, None] * (np.pi / 6 + np.deg2rad(0.1) * np.sin(2 * np.pi * t / (3.64 * 86400.0)))
    t0 = time.perf_counter()
    cl.simulate_jitter(psi, fs, dur, mode, True, CFG, seed=1)
    t_stage = time.perf_counter() - t0
    print(f"full stage simulate_jitter (3 satellites, noise, margins, attributes): {t_stage:.3f} s")

    if not args.skip_dlsim:
        sys = cl.closed_loop(mode, CFG, fs)
        t0 = time.perf_counter()
        _, y, _ = signal.dlsim((sys.A, sys.B, sys.C, sys.D, sys.dt), np.vstack([w, nd]).T)
        t_dlsim = time.perf_counter() - t0
        err = np.max(np.abs(y[:, :4].T - pos)) / np.max(np.abs(pos))
        print(f"scipy dlsim, same closed loop, one satellite-day: {t_dlsim:.3f} s")
        print(f"speed-up numba / dlsim: {t_dlsim / t_kernel:.1f}x   (max relative difference {err:.1e})")


if __name__ == "__main__":
    main()
