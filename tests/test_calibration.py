"""Estimator calibration over seeds: slow, run with TQPIPE_SLOW=1 (not in CI).

With the DWS sensing noise as the only error, the scatter of the estimates over >= 20 seeds
must agree with the reported sigma and the Fisher sigma within a factor of 2.
"""

import os

import numpy as np
import pytest

from tqpipe.physics import noise
from tqpipe.study.channel import ChannelInputs, estimate_variant
from tqpipe.physics.closedloop import simulate_jitter
from tqpipe.config import validate_config
from tqpipe.physics.instrument import simulate_measurements
from tqpipe.physics.orbits import simulate_orbits
from tqpipe.physics.orbits import tdi_delays
from tqpipe.tdi import TdiSettings, load_catalogue, run_tdi

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(os.environ.get("TQPIPE_SLOW") != "1", reason="slow: set TQPIPE_SLOW=1")]

N_SEEDS = 20
DURATION = 3600.0
FS = 5.0


def test_sigma_and_fisher_match_scatter_with_dws_noise_only():
    cfg = validate_config({})
    cat = load_catalogue()
    orb = simulate_orbits(DURATION, FS, cfg["orbit"], 1)
    quiet = {s: {"enabled": False} for s in noise.SOURCES}
    ests, sig, fis = [], [], []
    truth = None
    for seed in range(N_SEEDS):
        # same TTL coefficients and jitter realisation every time; only the DWS noise changes
        cl = dict(cfg["closed_loop"])
        jit = simulate_jitter(orb["psi"], FS, DURATION, "single", False, cl, 1)
        noisy = simulate_jitter(orb["psi"], FS, DURATION, "single", False, cl, 1000 + seed)
        jit = jit.assign(dws_eta_measured=jit["dws_eta"] + (noisy["dws_eta_measured"] - noisy["dws_eta"]),
                         dws_phi_measured=jit["dws_phi"] + (noisy["dws_phi_measured"] - noisy["dws_phi"]))
        meas = simulate_measurements(orb, jit, quiet, cfg["ttl"], cfg["instrument"], 1)
        td = run_tdi(meas, tdi_delays(orb, meas["time"].values, True), FS,
                     ["X", "Y", "Z", "C3_14_r1", "C3_14_r2", "C3_14_r3"], TdiSettings(clock_correction="off"))
        ds = estimate_variant(ChannelInputs(orb, jit, meas, td), cat, "C3_14", "hf", cfg["estimation"], cfg["tdi"])
        ests.append(ds["estimate"].values)
        sig.append(ds["sigma"].values)
        fis.append(ds["fisher_sigma"].values)
        truth = ds["truth"].values
    scatter = np.std(ests, axis=0, ddof=1)
    const = np.array([p.endswith("constant") for p in ds["param"].values])
    r_sigma = np.mean(sig, axis=0)[const] / scatter[const]
    r_fisher = np.mean(fis, axis=0)[const] / scatter[const]
    bias = (np.mean(ests, axis=0) - truth)[const] / scatter[const]
    print(f"sigma/scatter median {np.median(r_sigma):.2f} [{r_sigma.min():.2f}, {r_sigma.max():.2f}]; "
          f"fisher/scatter median {np.median(r_fisher):.2f} [{r_fisher.min():.2f}, {r_fisher.max():.2f}]; "
          f"|bias|/scatter median {np.median(np.abs(bias)):.1f}")
    assert 0.5 < np.median(r_sigma) < 2.0
    assert 0.5 < np.median(r_fisher) < 2.0
