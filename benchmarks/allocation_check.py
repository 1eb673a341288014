"""Beyond the paper over seeds: the subtraction options and readouts (``--part seeds``), and three
points of the DWS allocation map checked by real runs (``--part map``). A study, not a test.

``seeds``: per seed, one in-process chain (config/config.yaml at ``--duration``, one variant
and channel family, ls and fd) estimated with the primary and with the averaged DWS readouts,
both with the Wiener subtraction reported beside the direct one. Per seed and readout: the
largest rise of X, Y, Z over no subtraction in 0.1–1 Hz (direct, Wiener), the peak residual
there, the flat ratio in X, and the bound's floor in X averaged/primary (median over 0.1–1 Hz).

``map``:
The map (``results/allocation.csv``, :mod:`tqpipe.study.allocation`) scales the stored
Cramér–Rao bound: the floor with (n/M)²|C|², the TTL with |C|², the estimation error as the
product tabulates it over the sensing noise. Here, per seed, a baseline run (config/config.yaml at ``--duration``, one
variant and channel family, ls and fd, Wiener subtraction reported) gives the map; at three of
its points the whole chain (closed loop, measurements, TDI, estimate) is run again with the
point's parameter. Per point it prints, over the seeds (mean ± standard deviation), the fd bound
in X, Y, Z (max over frequency / requirement) that the map predicts from the baseline, the one
the run computes itself, and the residual the run achieves (fd's, direct and Wiener).
The map holds where the predicted and computed bounds agree within the seed-to-seed spread.

    python benchmarks/allocation_check.py --part seeds|map [--seeds 1 2 3 4] [--duration 21600]
                                          [--reference-seed 1] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import xarray as xr

from tqpipe.config import deep_merge, load_config
from tqpipe.physics.closedloop import noise_only_jitter, simulate_jitter
from tqpipe.physics.instrument import simulate_measurements
from tqpipe.physics.orbits import simulate_orbits, tdi_delays
from tqpipe.study.allocation import Reference, bound_psd, product_allocation
from tqpipe.study.channel import ChannelInputs, channel_rotations, estimate_variant
from tqpipe.tdi import TdiSettings, load_catalogue, run_tdi

#: the three points: (name, axis, reading, subtraction, days); the axis' value is the map's
#: allocation of the first seed's baseline at that reading, subtraction and length
POINTS = (("dws_asd", "sensing", "flat", "direct", 1.0),
          ("magnitude", "magnitude", "flat", "wiener", 10.0),
          ("magnification", "sensing", "per_link_nsf", "direct", 10.0))

READING_VAR = {"flat": "requirement_flat_asd", "per_link_nsf": "requirement_asd"}


def run_chain(cfg: dict, seed: int, mode: str, family: str, band: str,
              readouts: tuple[str, ...] = ("primary",)) -> list[xr.Dataset]:
    """The estimate products of one variant and channel family from a whole in-process chain,
    one per entry of ``readouts`` (``estimation.dws_readouts``)."""
    dur, fs = float(cfg["duration"]), float(cfg["fs"])
    orb = simulate_orbits(dur, fs, cfg["orbit"], seed)
    jit = simulate_jitter(orb["psi"], fs, dur, mode, False, cfg["closed_loop"], seed)
    sim = noise_only_jitter(orb["psi"], fs, dur, mode, cfg["closed_loop"], seed)
    meas = simulate_measurements(orb, jit, cfg["noise"], cfg["ttl"], cfg["instrument"], seed)
    catalogue = load_catalogue()
    chans = ["X", "Y", "Z", *channel_rotations(family, catalogue)]
    td = run_tdi(meas, tdi_delays(orb, meas["time"].values, True), fs, chans, TdiSettings.from_config(cfg["tdi"]))
    inputs = ChannelInputs(orb, jit, meas, td, noise_only=sim)
    est = dict(cfg["estimation"], estimators=["ls", "fd"], subtraction="wiener")
    return [estimate_variant(inputs, catalogue, family, band, dict(est, dws_readouts=r), cfg["tdi"], seed)
            for r in readouts]


def seed_row(primary: xr.Dataset, average: xr.Dataset) -> dict:
    """The subtraction and readout numbers of one seed (``--part seeds``)."""
    f = primary["frequency"].values
    band = (f >= 0.1) & (f <= 1.0)
    row = {}
    for name, ds in (("primary", primary), ("average", average)):
        before = ds["before_asd"].values[:, band]
        flat_x = ds["requirement_flat_asd"].sel(channel="X").values[band]
        row[name] = {
            "after_before_direct": float((ds["after_asd"].values[:, band] / before).max()),
            "after_before_wiener": float((ds["after_asd_wiener"].values[:, band] / before).max()),
            "peak_residual_direct_pm": float(1e12 * ds["residual_asd"].values[:, band].max()),
            "peak_residual_wiener_pm": float(1e12 * ds["residual_asd_wiener"].values[:, band].max()),
            "flat_x_direct": float((ds["residual_asd"].sel(channel="X").values[band] / flat_x).max()),
            "flat_x_wiener": float((ds["residual_asd_wiener"].sel(channel="X").values[band] / flat_x).max())}
    floor = [ds["bound_floor_asd"].sel(channel="X").values[band] for ds in (primary, average)]
    row["floor_average_over_primary"] = float(np.median(floor[1] / floor[0]))
    return row


def predicted(base: xr.Dataset, axis: str, scale: float, reading: str) -> dict[str, float]:
    """The fd bound at the point, direct and Wiener, as the map predicts it from the baseline's
    product (max ratio over X, Y, Z)."""
    kw = {"sensing_scale": scale} if axis == "sensing" else {"magnitude_scale": scale}
    psd = bound_psd(base, "fd", **kw)
    r = base[READING_VAR[reading]].values
    return {k: float(np.max(np.sqrt(v) / r)) for k, v in psd.items()}


def measured(ds: xr.Dataset, reading: str) -> dict[str, float]:
    """The run's own fd bound and its achieved residuals (direct, Wiener), max ratio over X, Y, Z."""
    r = ds[READING_VAR[reading]].values
    sel = ds.sel(bound="fd")
    p = sel["bound_residual_asd"].values ** 2
    s = ds["ttl_asd"].values ** 2
    return {"bound_direct": float(np.max(np.sqrt(p) / r)), "bound_wiener": float(np.max(np.sqrt(s * p / (s + p)) / r)),
            "achieved_direct": float(np.max(ds["residual_asd"].values / r)),
            "achieved_wiener": float(np.max(ds["residual_asd_wiener"].values / r))}


def point_config(cfg: dict, name: str, value: float) -> dict:
    """``cfg`` with the point's parameter set."""
    over = {"dws_asd": {"closed_loop": {"dws": {"asd": value}}}, "magnitude": {"ttl": {"magnitude": value}},
            "magnification": {"closed_loop": {"dws": {"magnification": value}}}}[name]
    return deep_merge(cfg, over)


def check_point(cfg: dict, bases: dict[int, xr.Dataset], point: tuple, ref: Reference,
                args: argparse.Namespace) -> dict:
    """Runs at one point of the map (``POINTS``) for every seed, against the map's prediction."""
    name, axis, reading, sub, days = point
    alloc = product_allocation(bases[args.reference_seed], "fd", days, reading, sub, ref)
    scale = alloc["sensing_scale" if axis == "sensing" else "magnitude_scale"]
    value = {"dws_asd": alloc["dws_asd_max"], "magnitude": alloc["magnitude_max"],
             "magnification": alloc["magnification_min"]}[name]
    rows = []
    for seed in args.seeds:
        ds = run_chain(point_config(cfg, name, value), seed, args.mode, args.channel, args.band)[0]
        rows.append({"seed": seed, **{f"predicted_{k}": v for k, v in predicted(bases[seed], axis, scale,
                                                                                reading).items()},
                     **measured(ds, reading)})
        print(json.dumps({"point": name, "value": value, **rows[-1]}), flush=True)
    cols = ("predicted_direct", "bound_direct", "achieved_direct", "predicted_wiener", "bound_wiener",
            "achieved_wiener")
    stats = {c: (np.mean([r[c] for r in rows]), np.std([r[c] for r in rows], ddof=1) if len(rows) > 1 else 0.0)
             for c in cols}
    print(f"| {name} = {value:.4g} ({reading}, {sub}, {days:g} d; scale {scale:.3f}) | "
          + " | ".join(f"{m:.3f} ± {s:.3f}" for m, s in stats.values()) + " |", flush=True)
    return {"value": value, "scale": scale, "reading": reading, "subtraction": sub, "days": days, "rows": rows}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", choices=("seeds", "map"), required=True)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4])
    ap.add_argument("--duration", type=float, default=21600.0)
    ap.add_argument("--mode", default="single")
    ap.add_argument("--channel", default="C3_14")
    ap.add_argument("--band", default="hf")
    ap.add_argument("--reference-seed", type=int, default=None,
                    help="the seed whose map gives the points (default: the first of --seeds)")
    ap.add_argument("--json", default=None, help="also write every number here")
    args = ap.parse_args()
    args.reference_seed = args.seeds[0] if args.reference_seed is None else args.reference_seed
    cfg = load_config("config/config.yaml", overrides={"duration": args.duration})
    dws, ttl = cfg["closed_loop"]["dws"], cfg["ttl"]
    ref = Reference(dws["asd"], dws["magnification"], ttl["magnitude"])
    out: dict = {"seeds": args.seeds, "per_seed": {}, "points": {}}
    bases = {}
    readouts = ("primary", "average") if args.part == "seeds" else ("primary",)
    for seed in dict.fromkeys([*args.seeds, args.reference_seed] if args.part == "map" else args.seeds):
        t0 = time.time()
        products = run_chain(cfg, seed, args.mode, args.channel, args.band, readouts)
        bases[seed] = products[0]
        if args.part == "seeds" and seed in args.seeds:
            out["per_seed"][seed] = seed_row(*products)
            print(json.dumps({"seed": seed, **out["per_seed"][seed]}), flush=True)
        print(f"seed {seed}: {time.time() - t0:.0f} s", flush=True)
    if args.part == "map":
        for point in POINTS:
            out["points"][point[0]] = check_point(cfg, bases, point, ref, args)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
