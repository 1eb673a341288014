"""What each closed_loop.dws option does to the loop, the estimate and the residual (study, not a test).

Two parts on one orbit and seed (config/config.yaml, every noise of the paper), one variant:

* ``loop``: per case a new closed-loop run with the option, then measurements, TDI and the
  estimate. Columns: true-angle ASD against the baseline per decade (rms over MOSAs and both
  angles), spectral radius, the constants' shift from the baseline estimate in units of the
  baseline σ (rms over the 24 constants), the projection of the estimate on the truth, and the
  peak residual/requirement (per_link_nsf) with its ratio to the baseline;
* ``readout``: the baseline run with only the primary readout replaced (``respond(true) +
  sensing noise``): the same true angles and TTL, so the differences are the estimation's alone;
* ``noise-free`` (``--part noise-free``): as ``readout``, with TTL the only signal and no sensing
  noise, where the fit is exact to its numerical floor: what a response error alone leaves.

Estimation with LS alone (the subtracting estimator; the others change none of these numbers).
Prints Markdown tables (docs/physics.md, "Closed loop").

    python benchmarks/dws_readout.py [--duration 21600] [--mode single] [--channel C3_14] [--band hf]
                                     [--part loop|noise-free]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy import signal

from tqpipe.config import deep_merge, load_config
from tqpipe.physics.closedloop import simulate_jitter
from tqpipe.physics.closedloop.readout import dws_readout
from tqpipe.physics.instrument import simulate_measurements
from tqpipe.physics.orbits import simulate_orbits, tdi_delays
from tqpipe.study.channel import ChannelInputs, channel_rotations, estimate_variant
from tqpipe.tdi import TdiSettings, load_catalogue, run_tdi

DECADES = ((1e-3, 1e-2), (1e-2, 1e-1), (1e-1, 1.0))
LOOP_CASES = {
    "baseline (white, linear)": {},
    "corner 0.1 Hz": {"corner": 0.1},
    "corner 1 Hz": {"corner": 1.0},
    "gain_error +0.05": {"gain_error": 0.05},
    "gain_error -0.05": {"gain_error": -0.05},
    "cross_talk 0.05": {"cross_talk": 0.05},
    "cubic 1e15 rad^-2": {"cubic": 1.0e15},
    "cubic 1e16 rad^-2": {"cubic": 1.0e16},
}
READOUT_CASES = {k: v for k, v in LOOP_CASES.items() if "corner" not in k}


def _decade_asd(jit) -> np.ndarray:
    """rms over MOSAs and both angles of the true-angle ASD per decade."""
    x = np.concatenate([jit["dws_eta"].values, jit["dws_phi"].values])
    f, p = signal.welch(x, fs=float(jit.attrs["fs"]), nperseg=2**13, detrend="linear")
    return np.array([np.sqrt(p[:, (f >= a) & (f < b)].mean()) for a, b in DECADES])


def _row(name: str, ds, ref, extra: str) -> str:
    """One table row: the constants' shift from the reference estimate (in its σ and relative to
    the truth's rms), the projection on the truth, the peak residual/requirement."""
    const = np.array([p.endswith("constant") for p in ds["param"].values])
    delta = (ds["estimate"].values - ref["estimate"].values)[const]
    in_sigma = np.sqrt(np.mean((delta / ref["sigma"].values[const]) ** 2))
    relative = np.sqrt(np.mean(delta**2) / np.mean(ref["truth"].values[const] ** 2))
    ratio = float(ds.attrs["max_residual_ratio"])
    return (f"| {name} | {extra}{in_sigma:.3g} σ, {relative:.2%} | {float(ds.attrs['observed_projection']):.4f} | "
            f"{ratio:.3g} (×{ratio / float(ref.attrs['max_residual_ratio']):.3g}) |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=21600.0)
    ap.add_argument("--mode", default="single")
    ap.add_argument("--channel", default="C3_14")
    ap.add_argument("--band", default="hf")
    ap.add_argument("--part", choices=("loop", "noise-free"), default="loop",
                    help="loop: the loop and readout tables; noise-free: the readout table without any noise")
    args = ap.parse_args()
    # the subtracting estimator alone (LS): the others do not change the estimate or residual reported here
    cfg = load_config("config/config.yaml", overrides={"duration": args.duration, "estimation": {"estimators": ["ls"]}})
    fs, seed, duration = cfg["fs"], cfg["seed"], args.duration
    cat = load_catalogue()
    orb = simulate_orbits(duration, fs, cfg["orbit"], seed)
    channels = ["X", "Y", "Z", *channel_rotations(args.channel, cat)]
    settings = TdiSettings(order=cfg["tdi"]["order"], clock_correction="on", reduce_modulation=True)

    quiet = args.part == "noise-free"
    noise_cfg = {s: dict(v, enabled=False) for s, v in cfg["noise"].items() if s != "f_min"} if quiet else cfg["noise"]
    if quiet:
        cfg["closed_loop"]["dws"]["enabled"] = False
        settings = TdiSettings(order=cfg["tdi"]["order"], clock_correction="off")

    def chain(dws: dict):
        cl = deep_merge(cfg["closed_loop"], {"dws": dws})
        jit = simulate_jitter(orb["psi"], fs, duration, args.mode, False, cl, seed)
        meas = simulate_measurements(orb, jit, noise_cfg, cfg["ttl"], cfg["instrument"], seed)
        td = run_tdi(meas, tdi_delays(orb, meas["time"].values, not quiet), fs, channels, settings)
        return jit, meas, td

    def estimate(jit, meas, td):
        return estimate_variant(ChannelInputs(orb, jit, meas, td), cat, args.channel, args.band,
                                cfg["estimation"], cfg["tdi"], seed)

    print(f"{args.mode} off, {args.channel} {args.band}, {duration:g} s, seed {seed}, {args.part}\n")
    print("| case | true-angle ASD / baseline, 1e-3–1e-2, 1e-2–0.1, 0.1–1 Hz | spectral radius | "
          "constants shift (rms; in σ, relative) | projection on truth | max residual / requirement |")
    print("|---|---|---|---|---|---|")
    base = None
    for name, dws in (LOOP_CASES if not quiet else {"baseline (white, linear)": {}}).items():
        t0 = time.time()
        jit, meas, td = chain(dws)
        ds = estimate(jit, meas, td)
        asd = _decade_asd(jit)
        if base is None:
            base = (jit, meas, td, ds, asd)
        loop = " / ".join(f"{a:.3f}" for a in asd / base[4])
        print(_row(name, ds, base[3], f"{loop} | {float(jit.attrs['closed_loop_spectral_radius']):.5f} | "),
              f"<!-- {time.time() - t0:.0f} s -->", flush=True)

    jit0, meas0, td0, ref, _ = base
    print("\nreadout only (the baseline's true angles and data; the primary readout replaced):\n")
    print("| case | constants shift (rms; in σ, relative) | projection on truth | max residual / requirement |")
    print("|---|---|---|---|")
    for name, dws in READOUT_CASES.items():
        model = dws_readout(deep_merge(cfg["closed_loop"], {"dws": dws}), fs)
        jit = jit0.copy(deep=True)
        for i in range(jit.sizes["mosa"]):
            eta, phi = jit0["dws_eta"].values[i], jit0["dws_phi"].values[i]
            er, pr = model.respond(i, eta, phi)
            jit["dws_eta_measured"].values[i] = er + (jit0["dws_eta_measured"].values[i] - eta)
            jit["dws_phi_measured"].values[i] = pr + (jit0["dws_phi_measured"].values[i] - phi)
        print(_row(name, estimate(jit, meas0, td0), ref, ""), flush=True)


if __name__ == "__main__":
    main()
