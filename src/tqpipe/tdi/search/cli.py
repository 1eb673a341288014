"""Command line ``tqpipe tdi search``: run the search and write the catalogue file."""

from __future__ import annotations

import argparse
import logging
from collections.abc import Sequence

from .find import SearchResult, search
from .residuals import ResidualSetup
from .write import write_catalogue

logger = logging.getLogger(__name__)


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    """Arguments of ``tqpipe tdi search`` (pass a sub-parser to wire it into the CLI)."""
    p = parser or argparse.ArgumentParser(prog="tqpipe tdi search",
                                          description="Search virtual-photon-path TDI combinations .")
    p.add_argument("--links", type=int, nargs="+", default=[16], choices=[12, 14, 16],
                   help="combination length(s) in links (default 16)")
    p.add_argument("--out", required=True, help="catalogue YAML file to write")
    p.add_argument("--kinds", default="null",
                   help="comma-separated kinds to measure and write: null,michelson,other,degenerate, "
                        "equal_arm:zeta|zero|michelson|other, or 'all' (default null)")
    p.add_argument("--max-residual", type=float, default=None,
                   help="write only classes with laser residual relative to X1 below this")
    p.add_argument("--rotations", action="store_true",
                   help="also write each class's rotations NAME_r1..r3 (an estimation channel family)")
    p.add_argument("--duration", type=float, default=ResidualSetup.duration,
                   help="length of the reference delays for the laser residual [s] (default 7200)")
    p.add_argument("--seed", type=int, default=ResidualSetup.delay_seed, help="seed of the reference delays")
    p.add_argument("--quiet", action="store_true")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """``tqpipe tdi search --links 16 --out FILE``; prints a summary, returns 0."""
    args = build_parser().parse_args(argv)
    kinds = None if args.kinds.strip() == "all" else [k.strip() for k in args.kinds.split(",") if k.strip()]
    ok = {"null", "michelson", "other", "degenerate"} | {f"equal_arm:{k}" for k in ("zeta", "zero", "michelson", "other")}
    bad = [k for k in (kinds or []) if k not in ok]
    if bad:
        raise SystemExit(f"--kinds: unknown kind(s) {bad}")
    setup = ResidualSetup(duration=args.duration, delay_seed=args.seed)
    results = []
    for L in args.links:
        r = search(L, setup=setup, kinds=kinds, progress=not args.quiet)
        results.append(r)
        if not args.quiet:
            print(format_summary(r))
    names = write_catalogue(results, args.out, kinds=kinds, max_residual=args.max_residual,
                            rotations=args.rotations)
    if not args.quiet:
        print(f"wrote {len(names)} entries to {args.out}")
    return 0


def format_summary(r: SearchResult) -> str:
    """Counts of one search and a line per null, known or equal-arm-special class."""
    c = r.counts
    lines = [f"{r.links} links: {c['walks_from_sc1']} walks from sc 1, {c['walk_classes']} walk classes, "
             f"{c['combinations']} combinations (modulo symmetry, sign, time shift; {c['vanishing_commuting']} "
             f"vanish for commuting delays): null {c['null']}, michelson {c['michelson']}, other {c['other']}, "
             f"degenerate {c['degenerate']} (all six delays equal: zeta {c['equal_arm:zeta']}, zero "
             f"{c['equal_arm:zero']}); {r.seconds:.1f} s"
             + (f"; measured {c['measured']}: residual/X1 < 1e-3: {c['residual_below_1e-3']}, "
                f"< 1e-1: {c['residual_below_1e-1']}" if "measured" in c else "")]
    for f in r.found:
        if f.known_as or f.kind == "null" or f.equal_arm in ("zeta", "zero"):
            res = "n/a" if f.residual is None else f"{f.residual:.3g}"
            sh = "n/a" if f.shift_residual is None else f"{f.shift_residual:.3g}"
            lines.append(f"  {f.name:14s} {f.kind:9s} {f.equal_arm:9s} {f.paths:44s} residual/X1 {res:>9s} (shift {sh:>9s})"
                         + (f"  = {f.known_as} [{f.match}]" if f.known_as else "")
                         + (f"  f={f.factor}" if f.factor else ""))
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
