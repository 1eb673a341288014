"""Benchmark of the tqpipe TDI engine against pytdi (measured in the same run).

1. X2 over one day at 5 Hz with time-varying delays (toy TianQin delays; tqpipe.physics.orbits if
   ``--orbits``): from the carrier beatnotes (η composed, pytdi ``X2``) and on η
   (pytdi ``X2_ETA``), build + evaluation, order 31 (delays order 5 for both).
2. 48 signals through one C3^14 rotation vs one single-signal evaluation:
   (a) the estimator's structure (48 regressors: per MOSA 4 RX angles through P_ij and
   4 TX angles of MOSA ji through P_ij D_ij, one pass via ``apply_regressors``);
   (b) a plain batch axis (every η carries 48 rows).
   Peak memory of the batch (tracemalloc peak of the evaluation, process max RSS).

Times are the best of two runs for tqpipe and one for pytdi; tqpipe's numba kernels are
compiled (or loaded from numba's cache) by a warm-up on 2000 samples first, so compile time
is excluded (pytdi has none).  tqpipe runs on one thread unless TQPIPE_TDI_THREADS asks for
more (its fused, rows and nesting passes; the bits are the same); pytdi on one.

Run:  .venv/bin/python benchmarks/tdi_vs_pytdi.py [--hours 24] [--no-pytdi] [--orbits]
"""

from __future__ import annotations

import argparse
import os
import resource
import time
import tracemalloc

import numba
import numpy as np

from tqpipe import labels
from tqpipe.tdi import DelayModel, apply_regressors, evaluate, load_catalogue, on_carriers
from tqpipe.testing import toy


def timed(fn, repeat=1):
    best = np.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--hours", type=float, default=24.0)
    ap.add_argument("--fs", type=float, default=5.0)
    ap.add_argument("--no-pytdi", action="store_true")
    ap.add_argument("--orbits", action="store_true", help="use tqpipe.physics.orbits.simulate_orbits delays")
    args = ap.parse_args()
    fs = args.fs
    n = int(args.hours * 3600 * fs)
    if args.orbits:
        from tqpipe.config import section_defaults
        from tqpipe.physics.orbits import simulate_orbits
        ltt = simulate_orbits(n / fs, fs, section_defaults("orbit"), 1)["ltt"].values
    else:
        ltt = toy.toy_delays(n, fs)
    rng = np.random.default_rng(np.random.SeedSequence([5150]))
    raw = {f"{k}_{m}": rng.standard_normal(n) for k in ("isi", "rfi", "tmi") for m in labels.MOSAS}
    etas = {f"eta_{m}": rng.standard_normal(n) for m in labels.MOSAS}
    cat = load_catalogue()
    X = cat["X"]
    Xraw = on_carriers(X)
    print(f"data: {n} samples ({n / fs / 3600:.1f} h at {fs} Hz), delays {'orbits' if args.orbits else 'toy'}, "
          f"|ddot| max {np.max(np.abs(np.gradient(ltt, 1 / fs, axis=1))):.2e}")
    print(f"threads: TQPIPE_TDI_THREADS={os.environ.get('TQPIPE_TDI_THREADS', 'unset')} "
          f"(NUMBA_NUM_THREADS={numba.config.NUMBA_NUM_THREADS}); load average {os.getloadavg()[0]:.2f}")

    # warm-up (numba JIT, cached on disk after the first run)
    small = DelayModel(ltt[:, :2000], fs)
    evaluate(Xraw, {k: v[:2000] for k, v in raw.items()}, small)

    # 1. X2 -----------------------------------------------------------------------------
    def tq_raw():
        dm = DelayModel(ltt, fs)
        return evaluate(Xraw, raw, dm, order=31)

    def tq_eta():
        dm = DelayModel(ltt, fs)
        return evaluate(X, etas, dm, order=31)

    t_tq_raw, (v_raw, sl_raw) = timed(tq_raw, repeat=2)
    t_tq_eta, (v_eta, sl_eta) = timed(tq_eta, repeat=2)
    print(f"tqpipe X2 from beatnotes: {t_tq_raw:.2f} s ({Xraw.n_terms()} terms, {len(Xraw.chains)} chains)")
    print(f"tqpipe X2 on eta:         {t_tq_eta:.2f} s ({X.n_terms()} terms)")
    if not args.no_pytdi:
        from pytdi import michelson

        delays = {f"d_{l}": ltt[k] for k, l in enumerate(labels.LINKS)}
        pmeas = {k.replace("isi_", "sci_").replace("rfi_", "ref_"): v for k, v in raw.items()}
        t_py_raw, p_raw = timed(lambda: michelson.X2.build(delays, fs, order=5)(pmeas, order=31, unit="phase"))
        t_py_eta, p_eta = timed(lambda: michelson.X2_ETA.build(delays, fs, order=5)(etas, order=31, unit="phase"))
        m = 40
        d1 = np.max(np.abs(v_raw[m:-m] - p_raw[sl_raw][m:-m])) / np.std(p_raw[sl_raw][m:-m])
        d2 = np.max(np.abs(v_eta[m:-m] - p_eta[sl_eta][m:-m])) / np.std(p_eta[sl_eta][m:-m])
        print(f"pytdi  X2 from beatnotes: {t_py_raw:.2f} s -> ratio pytdi/tqpipe = {t_py_raw / t_tq_raw:.1f}x "
              f"(max rel. difference {d1:.1e})")
        print(f"pytdi  X2 on eta:         {t_py_eta:.2f} s -> ratio pytdi/tqpipe = {t_py_eta / t_tq_eta:.1f}x "
              f"(max rel. difference {d2:.1e})")

    # 2. 48 signals through one C3^14 rotation --------------------------------------------
    C = cat["C3_14_r1"]
    dm = DelayModel(ltt, fs)
    evaluate(C, etas, dm)  # advancements solved once, shared (as in the pipeline)
    t_one, _ = timed(lambda: evaluate(C, etas, dm), repeat=2)
    regs = rng.standard_normal((48, n))

    def estimator_batch():
        rx = {m: regs[8 * k:8 * k + 4] for k, m in enumerate(labels.MOSAS)}
        tx = {m: regs[8 * k + 4:8 * k + 8] for k, m in enumerate(labels.MOSAS)}
        out, _ = apply_regressors(C, rx, tx, dm)
        return out, sum(v.shape[0] for v in out.values())

    tracemalloc.start()
    t_est, (_, used) = timed(estimator_batch, repeat=2)
    _, peak_est = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(f"C3_14_r1 one signal set:             {t_one:.2f} s")
    print(f"C3_14_r1 48 regressors (RX P_ij / TX P_ij D_ij, {used} signals): {t_est:.2f} s = "
          f"{t_est / t_one:.2f}x one evaluation; tracemalloc peak {peak_est / 2**20:.0f} MB")

    batch = {k: np.broadcast_to(v, (48, n)).copy() for k, v in etas.items()}
    tracemalloc.start()
    t_b, _ = timed(lambda: evaluate(C, batch, dm), repeat=2)
    _, peak_b = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(f"C3_14_r1 batch axis (every eta 48 rows): {t_b:.2f} s = {t_b / t_one:.2f}x one evaluation; "
          f"tracemalloc peak {peak_b / 2**20:.0f} MB (+ {sum(v.nbytes for v in batch.values()) / 2**20:.0f} MB inputs)")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"process max RSS: {rss:.0f} MB")


if __name__ == "__main__":
    main()
