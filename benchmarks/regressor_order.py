"""Interpolation error of the TTL regressors per Lagrange order, against the sensing-noise floor in X.

The regressors (measured DWS angles through a TDI combination) are slowly varying, band-limited
signals: they do not need the laser's interpolation order. For each order this pushes the
true-coefficient model θ·R through X and compares it with the same model at the reference
order (the laser's, ``tdi.order``): the error's ASD over ``--band`` divided by the ASD of the
noise X carries besides TTL (X minus the true TTL in X). The regressors' order
(``estimation.regressor_order``) must keep that ratio at or below 1e-3.

The same bound holds for how the drift terms are formed: the library takes the phasemeter
filter of α·dt as dt times the filtered α and the chain of x·dt as (dt - τ) times the chain of x
(``docs/estimation.md``). The last lines compare that model with the one built the long way
(each α·dt filtered as it is and pushed through X as a signal of its own), at the reference order.

    python benchmarks/regressor_order.py RESULTS_DIR [--variant single_off] [--orders 3 5 7 ...]

RESULTS_DIR is the ``results/`` of any run (orbits, jitter, measurements and TDI of the variant).
Never part of the test suite.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from tqpipe.study import channel as one_channel

from tqpipe import estimation, labels, stages
from tqpipe.config import section_defaults
from tqpipe.estimation import subtract
from tqpipe.estimation.regressors import DIRECTIONS
from tqpipe.labels import reverse
from tqpipe.tdi import regressor_rows
from tqpipe.physics.orbits import tdi_delays
from tqpipe.spectra import tdi_asd

from tqpipe.tdi.delays import DelayModel


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", type=Path)
    ap.add_argument("--variant", default="single_off")
    ap.add_argument("--orders", type=int, nargs="+", default=[3, 5, 7, 9, 11, 13, 15, 21])
    ap.add_argument("--reference", type=int, default=41)
    ap.add_argument("--band", type=float, nargs=2, default=[1e-3, 1.0])
    ap.add_argument("--used", type=int, default=int(section_defaults("estimation")["regressor_order"]),
                    help="the order the estimates use (default: estimation.regressor_order's)")
    args = ap.parse_args()
    r = args.results
    orbits = stages.read_orbits(r / "orbits.nc")
    jitter = stages.read_jitter(r / "jitter" / f"{args.variant}.nc")
    meas = stages.read_measurements(r / "measurements" / f"{args.variant}.nc")
    tdi = stages.read_tdi(r / "tdi" / f"{args.variant}.nc")
    fs = float(orbits.attrs["sampling_rate"])
    t = orbits["time"].values
    ltt = tdi_delays(orbits, t, True)
    delays = DelayModel(ltt, fs, delay_order=5)
    x_comb = stages.load_tdi_catalogue([])["X"]
    eta, phi = one_channel._angles(jitter, "_measured")
    dt = t - float(meas.attrs["ttl_drift_epoch"])
    aa = one_channel.phasemeter_filter(meas)
    truth = meas["ttl_coefficients"].sel(mosa=list(labels.MOSAS)).values.reshape(-1)

    def model(order: int) -> tuple[np.ndarray, slice]:
        values, sl = estimation.build_regressors(x_comb, eta, phi, dt, delays, order, weights=truth, prefilter=aa)
        return values[0], sl

    def explicit_model(order: int) -> tuple[np.ndarray, slice]:
        """θ·R with every drift signal α·dt filtered and pushed through X as it is."""
        lost = aa.half_length
        dm = delays.sliced(slice(lost, t.size - lost))
        items = []
        for direction in DIRECTIONS:
            for ij in (m for m in labels.MOSAS if f"eta_{m}" in x_comb.measurements):
                m = ij if direction == "rx" else reverse(ij)
                k = labels.MOSAS.index(m)
                signals = aa.apply(np.stack([eta[k], eta[k] * dt, phi[k], phi[k] * dt]))
                base = (k * 2 + DIRECTIONS.index(direction)) * 4
                items.append((m, direction, truth[None, base: base + 4] @ signals))
        out, valid = regressor_rows(x_comb, items, dm, fs, order)
        return out.sum(axis=0), slice(valid.start + lost, valid.stop + lost)

    # the floor: X without its TTL (the true TTL through X at the reference order)
    m_off = int(np.searchsorted(t, meas["time"].values[0]))
    meas_delays = delays.sliced(slice(m_off, m_off + meas.sizes["time"]))
    true_x, sl_x = subtract.tdi_of_eta({"X": x_comb}, meas["ttl_true"].sel(mosa=list(labels.MOSAS)).values,
                                       meas_delays, fs, args.reference)["X"]
    offset = int(np.searchsorted(t, tdi["time"].values[0]))
    series = {"data": (tdi["tdi"].sel(channel="X").values, slice(offset, offset + tdi.sizes["time"])),
              "true": (true_x, slice(sl_x.start + m_off, sl_x.stop + m_off)), "ref": model(args.reference)}
    series |= {f"o{o}": model(o) for o in args.orders}
    series |= {"explicit": explicit_model(args.reference), "explicit_used": explicit_model(args.used)}
    common = subtract.align(series)[0]
    kw = {"fmin": args.band[0], "fmax": args.band[1]}
    f, floor = tdi_asd(common["data"] - common["true"], fs, **kw)
    _, ttl = tdi_asd(common["ref"], fs, **kw)
    print(f"{args.variant}: {common['ref'].size / fs / 3600:.1f} h, X over {args.band[0]:g}-{args.band[1]:g} Hz, "
          f"floor {floor.min():.3g}-{floor.max():.3g} m/Hz^1/2, TTL up to {ttl.max():.3g}")
    print("order  max(error ASD / floor)  at Hz    max(error ASD / TTL ASD)")
    for o in args.orders:
        _, err = tdi_asd(common[f"o{o}"] - common["ref"], fs, **kw)
        k = int(np.argmax(err / floor))
        print(f"{o:5d}  {err[k] / floor[k]:22.3g}  {f[k]:6.3f}  {np.max(err / ttl):.3g}")
    for label, a, b in (("drift terms formed as dt F(alpha), order ref", "ref", "explicit"),
                        (f"the same at order {args.used} against the long way at ref", f"o{args.used}", "explicit"),
                        (f"the long way at order {args.used} against ref", "explicit_used", "explicit")):
        if a not in common:
            continue
        _, err = tdi_asd(common[a] - common[b], fs, **kw)
        k = int(np.argmax(err / floor))
        print(f"{label}: {err[k] / floor[k]:.3g} of the floor at {f[k]:.3f} Hz, {np.max(err / ttl):.3g} of the TTL")


if __name__ == "__main__":
    main()
