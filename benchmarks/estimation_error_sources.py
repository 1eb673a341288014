"""Which error source limits the TTL estimate? (diagnostic study, not part of the tests)

Runs one estimation variant three times on the same orbit and closed-loop realisation: with
the instrument noise only (noiseless DWS readout), with the DWS sensing noise only (no
instrument noise) and with both. Prints the median relative error of the constant
coefficients, the median |error|/sigma (about 1 for an unbiased, honestly calibrated fit; much
larger for a bias such as the errors-in-variables shrinkage) and the max residual/requirement.

    python benchmarks/estimation_error_sources.py [duration_s] [mode] [channel] [band]
"""

import sys

import numpy as np

from tqpipe.physics import noise
from tqpipe.study.channel import ChannelInputs, channel_rotations, estimate_variant
from tqpipe.physics.closedloop import simulate_jitter
from tqpipe.config import load_config
from tqpipe.physics.instrument import simulate_measurements
from tqpipe.physics.orbits import simulate_orbits
from tqpipe.physics.orbits import tdi_delays
from tqpipe.tdi import TdiSettings, load_catalogue, run_tdi


def main(duration: float = 21600.0, mode: str = "symmetric", channel: str = "C3_14", band: str = "hf") -> None:
    cfg = load_config("config/config.yaml")
    fs, seed = cfg["fs"], cfg["seed"]
    cat = load_catalogue()
    orb = simulate_orbits(duration, fs, cfg["orbit"], seed)
    channels = ["X", "Y", "Z", *channel_rotations(channel, cat)]
    for label, instrument_noise, dws_noise in (("instrument noise only", True, False),
                                               ("DWS noise only", False, True), ("both", True, True)):
        cl = dict(cfg["closed_loop"], dws=dict(cfg["closed_loop"]["dws"], enabled=dws_noise))
        jit = simulate_jitter(orb["psi"], fs, duration, mode, False, cl, seed)
        ncfg = {s: dict(cfg["noise"][s], enabled=cfg["noise"][s]["enabled"] and instrument_noise)
                for s in noise.SOURCES}
        meas = simulate_measurements(orb, jit, ncfg, cfg["ttl"], cfg["instrument"], seed)
        td = run_tdi(meas, tdi_delays(orb, meas["time"].values, True), fs, channels,
                     TdiSettings(order=cfg["tdi"]["order"], clock_correction="on" if instrument_noise else "off",
                                 reduce_modulation=True))
        ds = estimate_variant(ChannelInputs(orb, jit, meas, td), cat, channel, band, cfg["estimation"], cfg["tdi"], seed)
        const = np.array([p.endswith("constant") for p in ds["param"].values])
        rel = np.abs(ds["error"].values[const]) / np.abs(ds["truth"].values[const])
        z = np.abs(ds["error"].values[const]) / ds["sigma"].values[const]
        print(f"{label:22s} {mode} {channel} {band} {duration / 3600:g} h: median |rel err| {np.median(rel):.3f}, "
              f"median |err|/sigma {np.median(z):.1f}, max residual/requirement "
              f"{ds.attrs['max_residual_ratio']:.3g}, in-band TTL/noise {ds.attrs['fit_signal_to_noise']:.3g}",
              flush=True)


if __name__ == "__main__":
    args = sys.argv[1:]
    main(float(args[0]) if args else 21600.0, *args[1:4])
