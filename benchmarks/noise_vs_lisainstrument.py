"""Benchmark of tqpipe.physics.noise: the full noise set for one day at 5 Hz vs lisainstrument.

tqpipe: ``generate_all`` — 6 lasers, 3 clocks, 6 modulation, 6 optical, 6 × (isi, tmi, rfi) ×
(carrier, sideband) readout, 6 test masses, 6 backlinks = 69 float64 streams.

lisainstrument 2.3, measured in the same run:
* full simulation: ``Instrument(size, dt, physics_upsampling=1, aafilter=None,
  orbits="static")`` with every noise off except laser, modulation, clock, test-mass,
  backlink and OMS (readout) — the comparable set — evaluated with ``export_numpy_core()``;
* noise generation only: the same 63 noise definitions (6 lasers, 3 clocks, 6 modulation,
  6 backlink, 6 test-mass, 6 × 6 OMS) drawn with ``lisainstrument.noisy.NoiseGen``.
Both use the same f_min (default 1e-5 Hz, ``noises_f_min_hz`` and ``clock_f_min_hz``), which
sets lisainstrument's IIR burn-in and tqpipe's padding.

Prints both times and the ratios (target: tqpipe ≥ 2x faster than the full simulation).
Never part of the test suite.

    .venv/bin/python benchmarks/noise_vs_lisainstrument.py [--days 1] [--fs 5] [--f-min 1e-5]
        [--workers 1] [--repeat 3] [--skip-full] [--skip-noise-only]
"""

from __future__ import annotations

import argparse
import logging
import time

import numpy as np

from tqpipe.physics import noise


def time_tqpipe(n: int, fs: float, f_min: float, workers: int, repeat: int) -> tuple[float, int]:
    best = float("inf")
    count = 0
    for i in range(repeat):
        t0 = time.perf_counter()
        out = noise.generate_all(n, fs, seed=1234 + i, config={"f_min": f_min}, workers=workers)
        best = min(best, time.perf_counter() - t0)
        count = sum(len(v) for v in out.values())
        assert all(np.all(np.isfinite(x)) for v in out.values() for x in v.values())
        del out
    return best, count


def _instrument(n: int, fs: float, f_min: float):
    from lisainstrument import Instrument

    inst = Instrument(size=n, dt=1.0 / fs, physics_upsampling=1, aafilter=None,
                      orbits="static", seed=1234, noises_f_min_hz=f_min, clock_f_min_hz=f_min)
    inst.disable_all_noises(excluding=["laser", "modulation", "clock", "test-mass",
                                       "backlink", "oms"])
    return inst


def time_lisainstrument_full(n: int, fs: float, f_min: float) -> float:
    t0 = time.perf_counter()
    inst = _instrument(n, fs, f_min)
    res = inst.export_numpy_core()
    elapsed = time.perf_counter() - t0
    del res
    return elapsed


def time_lisainstrument_noise_only(n: int, fs: float, f_min: float) -> tuple[float, int]:
    from lisainstrument.noisy import NoiseGen
    from lisainstrument.orbiting.constellation_enums import MosaID, SatID

    inst = _instrument(n, fs, f_min)
    defs = inst.get_noise_defs()
    per_mosa = ["laser", "modulation", "backlink", "testmass", "oms_sci_carrier", "oms_sci_usb",
                "oms_tmi_carrier", "oms_tmi_usb", "oms_ref_carrier", "oms_ref_usb"]
    nds = [getattr(defs, f"noise_def_{k}")(m) for k in per_mosa for m in MosaID]
    nds += [defs.noise_def_clock(sc) for sc in SatID]
    t0 = time.perf_counter()
    for nd in nds:
        x = NoiseGen(nd, 1234).generate(n)
        assert x.shape == (n,)
    return time.perf_counter() - t0, len(nds)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--days", type=float, default=1.0)
    ap.add_argument("--fs", type=float, default=5.0)
    ap.add_argument("--f-min", type=float, default=noise.F_MIN)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-full", action="store_true")
    ap.add_argument("--skip-noise-only", action="store_true")
    args = ap.parse_args()
    logging.getLogger("lisainstrument").setLevel(logging.ERROR)
    n = int(round(args.days * 86400.0 * args.fs))
    print(f"{n} samples at {args.fs} Hz ({args.days} d), f_min = {args.f_min:g} Hz, "
          f"FFT buffer {noise.pad_length(n, args.fs, args.f_min)} samples")

    t_tq, count = time_tqpipe(n, args.fs, args.f_min, args.workers, args.repeat)
    print(f"tqpipe.physics.noise.generate_all, {count} streams, workers={args.workers}: "
          f"{t_tq:.2f} s (best of {args.repeat}), {t_tq / count * 1e3:.1f} ms/stream")

    if not args.skip_noise_only:
        t_no, cnt = time_lisainstrument_noise_only(n, args.fs, args.f_min)
        print(f"lisainstrument 2.3 noise generation only (NoiseGen), {cnt} streams: {t_no:.2f} s, "
              f"{t_no / cnt * 1e3:.1f} ms/stream  -> per-stream ratio "
              f"{(t_no / cnt) / (t_tq / count):.1f}x")
    if not args.skip_full:
        t_full = time_lisainstrument_full(n, args.fs, args.f_min)
        ratio = t_full / t_tq
        print(f"lisainstrument 2.3 full simulation (physics_upsampling=1, aafilter=None, "
              f"comparable noises): {t_full:.2f} s")
        print(f"ratio lisainstrument/tqpipe: {ratio:.1f}x  target >= 2x: "
              f"{'PASS' if ratio >= 2 else 'FAIL'}")


if __name__ == "__main__":
    main()
