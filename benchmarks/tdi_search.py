"""Benchmark: full virtual-photon-path search, 12, 14 and 16 links.

Runs the complete search (enumeration, exact commuting laser check, symmetry reduction,
classification, first-order laser residual of *every* class relative to X1 on 2 h of
the analytic reference delays), checks determinism of the 16-link counts, and writes the null
channels to a catalogue file.  Target: 16 links < 10 min on 2 cores.

    .venv/bin/python benchmarks/tdi_search.py [--out benchmarks/out/tdi_search_nulls.yaml]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from tqpipe.tdi import load_catalogue
from tqpipe.tdi import search as S


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "out", "tdi_search_nulls.yaml"))
    ap.add_argument("--links", type=int, nargs="+", default=[12, 14, 16])
    args = ap.parse_args(argv)
    results = []
    for L in args.links:
        t0 = time.perf_counter()
        r = S.search(L, kinds=None)
        dt = time.perf_counter() - t0
        results.append(r)
        print(S.format_summary(r))
        best = sorted(r.found, key=lambda f: f.residual)[:12]
        print(f"  lowest residuals/X1 ({L} links):")
        for f in best:
            print(f"    {f.residual:9.3g} (shift {f.shift_residual:9.3g})  {f.kind:9s} {f.equal_arm:9s} {f.paths}"
                  + (f"  = {f.known_as}" if f.known_as else ""))
        print(f"  wall time {L} links: {dt:.1f} s" + ("  (target < 600 s)" if L == 16 else ""), flush=True)
        if L == 16 and dt > 600:
            print("FAIL: 16-link search slower than 10 min", file=sys.stderr)
            return 1
    if 16 in args.links:
        again = S.search(16, measure=False)
        r16 = results[args.links.index(16)]
        same = again.counts == {k: v for k, v in r16.counts.items() if k in again.counts} and \
            [f.commuting_key for f in sorted(again.found, key=lambda f: f.commuting_key)] == \
            [f.commuting_key for f in sorted(r16.found, key=lambda f: f.commuting_key)]
        print(f"16-link enumeration deterministic: {same}")
    alike = S.ResidualMeter(S.ResidualSetup(drift_alike=True))
    cat = load_catalogue()
    print("residual/X1 with d_ij and d_ji drifting alike: "
          + ", ".join(f"{k} {alike.measured(cat[k]):.3g}" for k in ("X", "C3_12_r1", "C3_14_r1", "C28_16_r1")))
    for r in results:
        for f in r.of_kind("null"):
            print(f"  drift alike: {f.links}-link null {f.paths}: {alike.measured(f.combination):.3g}")
    names = S.write_catalogue(results, args.out, kinds=["null", "equal_arm:zeta"])
    load_catalogue(extra=[args.out])
    print(f"wrote {len(names)} null / equal-arm-zeta entries to {args.out} (loads with load_catalogue(extra=[...]))")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
