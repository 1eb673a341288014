"""Acceptance: measurement model (tqpipe.physics.instrument) through the TDI engine.

Data: 6 h at 5 Hz (orbit + symmetric-mode jitter built once per module), 1-2 h crops for the
bookkeeping tests. With 6 h the spectra (tqpipe.testing.toy.residual_asd, long segment n/4)
resolve down to ~2e-4 Hz; every spectral check is restricted to what the data resolve and
says so. The requirement curve is 0.3 pm/Hz^1/2 NSF single-link noise in every eta pushed
through the channel's own polynomials with constant delays (tqpipe.study.requirement.per_link_asd).
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from tqpipe.study import budget, requirement

from tqpipe import labels

from tqpipe.physics import noise, phasemeter
from tqpipe.tdi import response
from tqpipe.physics.closedloop import simulate_jitter
from tqpipe.config import section_defaults, validate_config
from tqpipe.constants import WAVELENGTH
from tqpipe.physics.instrument import beatnote_frequencies, simulate_measurements
from tqpipe.physics.sources import add_term
from tqpipe.physics.orbits import simulate_orbits
from tqpipe.tdi import DEFAULT_CHANNELS, TdiSettings, apply_polynomial, evaluate, load_catalogue, run_tdi
from tqpipe.testing.toy import residual_asd

FS = 5.0
T_LONG = 6 * 3600.0
SEED = 20250101
ORBIT = {"radius": 1.0e8, "eccentricity": 2.0e-3, "ranging_bias": {"distribution": "uniform", "magnitude": 3.0e-9}}
FMIN_6H = 2e-4          # lowest bin the 6 h spectra resolve (long Welch segment of 1.5 h)
MEAS_VARS = ("isi_carrier", "tmi_carrier", "rfi_carrier", "isi_sideband", "tmi_sideband", "rfi_sideband", "ttl_true")
CAT = load_catalogue()
REQUIREMENT = section_defaults("requirement")


@pytest.fixture(scope="module")
def inputs():
    orb = simulate_orbits(T_LONG, FS, ORBIT, SEED)
    jit = simulate_jitter(orb["psi"], FS, T_LONG, "symmetric", False, validate_config({})["closed_loop"], SEED)
    return orb, jit


@pytest.fixture(scope="module")
def short(inputs):
    """First hour of the inputs."""
    orb, jit = inputs
    n = int(3600 * FS)
    return orb.isel(time=slice(0, n)), jit.isel(time=slice(0, n))


def only(*sources: str, **levels) -> dict:
    """noise config with only ``sources`` enabled (default levels unless given)."""
    cfg = {name: {"enabled": name in sources} for name in noise.SOURCES}
    for name, level in levels.items():
        cfg[name]["level"] = level
    return cfg


def measure(orb, jit, ncfg, ttl=False, seed=SEED, kept=None):
    return simulate_measurements(orb, jit, ncfg, {"enabled": ttl}, None, seed, kept)


def delays(orb, meas, bias):
    ltt = orb["ltt"].sel(link=list(labels.LINKS), time=meas["time"]).values
    if bias:
        ltt = ltt + orb["ranging_bias"].sel(link=list(labels.LINKS)).values[:, None]
    return ltt


def tdi(orb, meas, bias, channels=("X",)):
    return run_tdi(meas, delays(orb, meas, bias), FS, list(channels),
                   TdiSettings(clock_correction="on", reduce_modulation=True))


def asd(ds, channel, var="tdi", fmin=FMIN_6H):
    return residual_asd(ds[var].sel(channel=channel).values, FS, fmin=fmin)


def true_delays(orb):
    return response.constant_delays(orb["ltt"].sel(link=list(labels.LINKS)).values)


def report(label, f, a):
    print(f"{label}: " + " ".join(f"{x:.2g}Hz:{y * 1e12:.3g}" for x, y in zip(f, a)) + " pm/Hz^1/2")


# --------------------------------------------------------------------------- transfers

def test_generic_transfer_reproduces_equal_arm_closed_forms():
    """budget's generic |Σ c e^{-2πifτ}| against hand closed forms (independent check)."""
    f = np.logspace(-4, 0, 200)
    L = 0.577
    x = response.equal_arm_transfer(CAT["X"], f, L)
    np.testing.assert_allclose(x["eta_12"], 4 * np.abs(np.sin(2 * np.pi * f * L) * np.sin(4 * np.pi * f * L)),
                               rtol=1e-9, atol=1e-12)
    c = response.equal_arm_transfer(CAT["C3_12_r1"], f, L)
    assert set(c) == {f"eta_{m}" for m in labels.MOSAS}
    for m in labels.MOSAS:
        np.testing.assert_allclose(c[f"eta_{m}"], 2 * np.abs(np.sin(np.pi * f * L)), rtol=1e-9, atol=1e-12)


# --------------------------------------------------------------------------- laser

def test_laser_only_residual_in_x(inputs):
    """Laser alone, true delays: X < 0.03 pm/Hz^1/2 over 2e-4-1 Hz (what 6 h resolve).
    With the ranging bias the residual is measured, reported, and must match the exact
    constant-delay prediction of the bias (the check that TDI really used the biased delays)."""
    orb, jit = inputs
    meas = measure(orb, jit, only("laser"))
    f, a0 = asd(tdi(orb, meas, bias=False), "X")
    report("X laser only, bias 0", f, a0)
    assert f[0] < 2.5e-4 and f[-1] > 0.8
    assert a0.max() < 0.03e-12, f"laser residual {a0.max() * 1e12:.3g} pm at {f[a0.argmax()]:.3g} Hz"

    fb, ab = asd(tdi(orb, meas, bias=True), "X")
    report("X laser only, 3 ns ranging bias", fb, ab)
    bias = orb["ranging_bias"].sel(link=list(labels.LINKS)).values
    td = true_delays(orb)
    pred = budget.analytic_source_asd(CAT["X"], ["laser"], fb, {l: td[l] + b for l, b in zip(labels.LINKS, bias)}, td)
    sel = (fb > 3e-3) & (fb < 0.8)
    ratio = ab[sel] / pred[sel]
    print(f"bias residual / constant-delay prediction: median {np.median(ratio):.3f}, range {ratio.min():.2f}-{ratio.max():.2f}")
    assert abs(np.median(ratio) - 1) < 0.15
    assert ab.max() > 5 * a0.max()


def test_laser_only_x_across_the_whole_band_with_the_anti_aliasing_stage(inputs):
    """Laser alone, bias 0, the pipeline's TDI order (41) and its one ASD estimator
    (spectra.tdi_asd): X <= 0.03 pm/Hz^1/2 over 1e-3-1 Hz; below 1e-3 Hz at most 1 % of the
    flat 0.3 pm/Hz^1/2 (breathing leaves a real second-order residual there); total rms over
    the whole spectrum (edges cut) <= 10 pm. Without the anti-aliasing stage X carried
    1.7 um/Hz^1/2 at 2-2.5 Hz and 0.5 um rms; with order 31 it is 0.046 pm/Hz^1/2 at 0.8-1 Hz."""
    from tqpipe.config import validate_config
    from tqpipe.spectra import tdi_asd

    orb, jit = inputs
    meas = measure(orb, jit, only("laser"))
    order = validate_config({})["tdi"]["order"]
    x = run_tdi(meas, delays(orb, meas, bias=False), FS, ["X"],
                TdiSettings(order=order, clock_correction="on", reduce_modulation=True))["tdi"].sel(channel="X").values
    f, a = tdi_asd(x, FS, fmin=1e-4, fmax=1.0)
    report("X laser only, AA stage, whole band", f, a)
    inband = f >= 1e-3
    assert a[inband].max() < 0.03e-12, f"{a[inband].max() * 1e12:.3g} pm at {f[inband][a[inband].argmax()]:.3g} Hz"
    assert f[0] < 1e-3 and a[~inband].max() < 0.01 * 0.3e-12  # 6 h resolve down to ~7e-4 Hz
    edge = int(200 * FS)
    rms = np.std(x[edge:-edge])
    print(f"X laser-only rms {rms * 1e12:.3g} pm")
    assert rms < 10e-12
    assert meas.attrs["aa_stop_attenuation_db"] > 190 and meas.attrs["aa_pass_ripple"] < 1e-9


# --------------------------------------------------------------------------- readout

@pytest.mark.parametrize("channel", ["X", "C3_12_r1"])
def test_readout_only_matches_analytic_transfer(inputs, channel):
    """Carrier readout alone (isi 0.5, tmi/rfi 0.15 pm NSF) vs the analytic transfer: the
    combination composed with ξ/η (on_carriers) with constant delays, one term per stream,
    median ratio over 1e-3-1 Hz within 15 %, uncorrected and corrected."""
    orb, jit = inputs
    meas = measure(orb, jit, only(*budget.READOUT_SOURCES))
    out = tdi(orb, meas, bias=True, channels=[channel])
    td = true_delays(orb)
    bias = orb["ranging_bias"].sel(link=list(labels.LINKS)).values
    tdi_d = {l: td[l] + b for l, b in zip(labels.LINKS, bias)}
    for var in ("tdi_uncorrected", "tdi"):
        f, a = asd(out, channel, var, fmin=1e-3)
        pred = budget.analytic_source_asd(CAT[channel], budget.READOUT_SOURCES, f, tdi_d, td)
        ratio = a / pred
        print(f"{channel} {var} readout sim/analytic: median {np.median(ratio):.3f} "
              f"(bins {ratio.min():.2f}-{ratio.max():.2f})")
        assert abs(np.median(ratio) - 1) < 0.15


# --------------------------------------------------------------------------- TTL

def test_ttl_consistency_between_instrument_and_tdi(short):
    """TTL alone: every channel of run_tdi equals the catalogue η-level combination of
    ttl_ij = ρ_RX,ij + D_ij ρ_TX,ji rebuilt here from ttl_coefficients and the true angles."""
    orb, jit = short
    meas = measure(orb, jit, only(), ttl=True)
    coef = meas["ttl_coefficients"].transpose("mosa", "direction", "angle", "term")
    t0 = float(meas.attrs["ttl_drift_epoch"])
    t = jit["time"].values
    ltt = orb["ltt"].sel(link=list(labels.LINKS)).values

    def rho(mosa, direction):
        c = coef.sel(mosa=mosa, direction=direction)
        ce = c.sel(angle="eta", term="constant").item() + c.sel(angle="eta", term="drift").item() * (t - t0)
        cp = c.sel(angle="phi", term="constant").item() + c.sel(angle="phi", term="drift").item() * (t - t0)
        return ce * jit["dws_eta"].sel(mosa=mosa).values + cp * jit["dws_phi"].sel(mosa=mosa).values

    etas, start, stop = {}, 0, len(t)
    for ij in labels.MOSAS:
        tx, sl = apply_polynomial({(f"D_{ij}",): 1.0}, rho(labels.reverse(ij), "tx"), ltt, FS, 31)
        etas[ij] = (sl, rho(ij, "rx")[sl] + tx)
        start, stop = max(start, sl.start), min(stop, sl.stop)
    # the measurements passed the phasemeter's anti-aliasing filter: so does the rebuilt TTL
    aa = phasemeter.from_taps(meas["phasemeter_filter_taps"].values, meas.attrs["laser_oversample"], FS)
    eta = {f"eta_{m}": aa.apply(etas[m][1][start - etas[m][0].start: stop - etas[m][0].start]) for m in labels.MOSAS}
    tt = t[start + aa.half_length: stop - aa.half_length]
    # the stored truth is the same thing
    ttl_true = meas["ttl_true"].sel(time=tt)
    for m in labels.MOSAS:
        np.testing.assert_allclose(ttl_true.sel(mosa=m).values, eta[f"eta_{m}"], rtol=0, atol=1e-12 * np.abs(eta[f"eta_{m}"]).max())

    out = tdi(orb, meas, bias=True, channels=DEFAULT_CHANNELS)
    ltt_b = delays(orb, xr.Dataset(coords={"time": tt}), bias=True)
    scale = max(np.abs(v).max() for v in eta.values())
    worst = {}
    for ch in DEFAULT_CHANNELS:
        ref, sl = evaluate(CAT[ch], eta, ltt_b, FS, 31)
        ref_t = tt[sl]
        common = np.intersect1d(ref_t, out["time"].values)
        assert common.size > 0.9 * out.sizes["time"]
        r = ref[np.searchsorted(ref_t, common)]
        norm = max(np.sqrt(np.mean(r ** 2)), 1e-3 * scale)  # C28 is ~1e-3 of the η for TianQin
        for var in ("tdi", "tdi_uncorrected"):
            got = out[var].sel(channel=ch, time=common).values
            worst[ch, var] = np.abs(got - r).max() / norm
    print("TTL consistency, max |run_tdi − direct| / rms(direct): "
          + ", ".join(f"{c}:{v:.1e}" for (c, var), v in worst.items() if var == "tdi"))
    bad = {k: v for k, v in worst.items() if not v < 1e-9}
    assert not bad, f"TTL inconsistency above 1e-9: {bad}"


# --------------------------------------------------------------------------- clock

def _constant_beatnotes(orb):
    """Orbit copy whose ltt_rate (used only for the beatnote Doppler plan and the sideband
    ḋ factor) is its time mean: constant beatnote frequencies."""
    out = orb.copy()
    out["ltt_rate"] = orb["ltt_rate"] * 0 + orb["ltt_rate"].mean("time")
    return out


def test_clock_noise_removed_with_constant_beatnotes(inputs):
    """Clock alone, modulation disabled, constant beatnotes: corrected X ≤ 10 % of the
    requirement over 2e-4-0.8 Hz (0.8: below X's zero at 1/(2L) ≈ 0.87 Hz, where the
    requirement curve vanishes)."""
    orb, jit = inputs
    orb_c = _constant_beatnotes(orb)
    out = tdi(orb_c, measure(orb_c, jit, only("clock")), bias=True)
    f, a = asd(out, "X")
    req = requirement.per_link_asd(CAT["X"], f, true_delays(orb), REQUIREMENT, noise.F_MIN)
    sel = f < 0.8
    ratio = a[sel] / req[sel]
    print(f"clock-only corrected X / requirement, constant beatnotes: max {ratio.max():.2e} at {f[sel][ratio.argmax()]:.2g} Hz")
    assert ratio.max() < 0.1
    fu, au = asd(out, "X", "tdi_uncorrected")
    assert au[sel].min() > 30 * req[sel].min()  # the test sees clock noise at all


def test_clock_noise_with_doppler_beatnotes(inputs):
    """Clock alone, modulation disabled, Doppler-drifting beatnotes (the pipeline case):
    uncorrected X matches the analytic clock transfer (time-averaged beatnotes) within 15 %;
    the correction suppresses it by > 100 in every bin (> 1000 in the median) and reaches ≤ 10 % of the requirement
    above 1e-2 Hz. Below, the beatnote-drift terms (docs/clock.md) leave up to ~1x the X
    requirement at 2e-4-1e-3 Hz (reported, not asserted against the requirement)."""
    orb, jit = inputs
    meas = measure(orb, jit, only("clock"))
    out = tdi(orb, meas, bias=True)
    f, ac = asd(out, "X")
    _, au = asd(out, "X", "tdi_uncorrected")
    td = true_delays(orb)
    bias = orb["ranging_bias"].sel(link=list(labels.LINKS)).values
    beat = {"isi": meas["isi_beatnote_frequency"].values, "rfi": meas["rfi_beatnote_frequency"].values,
            "tmi": meas["tmi_beatnote_frequency"].values}
    pred = budget.analytic_source_asd(CAT["X"], ["clock"], f, {l: td[l] + b for l, b in zip(labels.LINKS, bias)},
                                      td, beatnotes=beat)
    req = requirement.per_link_asd(CAT["X"], f, td, REQUIREMENT, noise.F_MIN)
    report("X clock only, uncorrected", f, au)
    report("X clock only, corrected", f, ac)
    print("corrected / requirement: " + " ".join(f"{x:.2g}" for x in ac / req))
    sel = (f > 1e-3) & (f < 0.8)
    ratio = au[sel] / pred[sel]
    assert abs(np.median(ratio) - 1) < 0.15, f"uncorrected clock vs analytic: median {np.median(ratio):.3f}"
    band = f < 0.8
    assert (au[band] / ac[band]).min() > 100 and np.median(au[band] / ac[band]) > 1000
    hi = (f > 1e-2) & (f < 0.8)
    assert (ac[hi] / req[hi]).max() < 0.1


def test_clock_with_modulation_reaches_modulation_floor(inputs):
    """Clock + modulation (paper level 2.7e-14 NSF): corrected X equals the modulation-only
    corrected floor within 10 % in every bin (clock noise is gone); numbers are reported
    against the requirement (the 10 %-of-requirement target does not hold at this level)."""
    orb, jit = inputs
    both = tdi(orb, measure(orb, jit, only("clock", "modulation")), bias=True)
    mod = tdi(orb, measure(orb, jit, only("modulation")), bias=True)
    f, ab = asd(both, "X")
    _, am = asd(mod, "X")
    _, au = asd(both, "X", "tdi_uncorrected")
    req = requirement.per_link_asd(CAT["X"], f, true_delays(orb), REQUIREMENT, noise.F_MIN)
    report("X clock+modulation, corrected", f, ab)
    report("X modulation only, corrected", f, am)
    for target in (1e-3, 1e-2, 0.1, 0.5):
        k = np.argmin(np.abs(np.log(f / target)))
        print(f"  {f[k]:.3g} Hz: uncorrected {au[k] * 1e12:.3g}, corrected {ab[k] * 1e12:.3g}, "
              f"modulation floor {am[k] * 1e12:.3g}, requirement {req[k] * 1e12:.3g} pm/Hz^1/2")
    band = f < 0.8
    np.testing.assert_allclose(ab[band], am[band], rtol=0.1)
    assert np.median(au[band] / ab[band]) > 3


# --------------------------------------------------------------------------- bookkeeping

def _close(a, b, what):
    """Equal to float rounding of the summed magnitudes."""
    for var in MEAS_VARS:
        x, y = a[var].values, sum(m[var].values for m in b)
        tol = 16 * np.finfo(float).eps * (np.abs(x) + sum(np.abs(m[var].values) for m in b)).max()
        err = np.abs(x - y).max()
        assert err <= tol, f"{what}: {var} off by {err:.3g} m (tolerance {tol:.3g})"


@pytest.mark.slow  # one instrument run per noise source, twice: over 10 s
def test_switching_one_source_off_changes_no_other_stream(short):
    """Superposition per stream. (1) all sources == Σ_s (s alone) for every source and TTL:
    if switching the others off changed any stream of s, its 'alone' run would differ from
    its part of the full run by O(1), not by rounding. (2) all − (all without s) == s alone
    for the laser (own synthesis path), the clock (enters every measurement) and TTL."""
    orb, jit = short
    full = measure(orb, jit, None, ttl=True)
    parts = {name: measure(orb, jit, only(name)) for name in noise.SOURCES}
    parts["ttl"] = measure(orb, jit, only(), ttl=True)
    for name, part in parts.items():
        assert any(np.any(part[v].values) for v in MEAS_VARS), f"{name} alone left every measurement zero"
    _close(full, list(parts.values()), "all vs sum of single sources")
    for name in ("laser", "clock", "ttl"):
        cfg = {s: {"enabled": s != name} for s in noise.SOURCES}
        without = measure(orb, jit, cfg, ttl=name != "ttl")
        _close(full, [without, parts[name]], f"all vs (all without {name}) + {name} alone")
    # one stream, bit for bit: readout alone is exactly the generated series (cut)
    alone = parts["readout_isi_carrier"]
    n = orb.sizes["time"]
    start = int(alone.attrs["cut_start"])
    aa = phasemeter.from_taps(alone["phasemeter_filter_taps"].values, alone.attrs["laser_oversample"], FS)
    for k, m in enumerate(labels.MOSAS):
        x = noise.generate("readout_isi_carrier", n, FS, None, noise.stream_rng(SEED, "readout_isi_carrier", m))
        # the generated series through the phasemeter filter (half its length lost per end)
        lo, hi = start - aa.half_length, start + alone.sizes["time"] + aa.half_length
        assert np.array_equal(alone["isi_carrier"].values[k], aa.apply(x[None, lo:hi])[0])
    assert not np.any(alone["tmi_carrier"].values) and not np.any(alone["isi_sideband"].values)


def _coupled(orb, meas, source, name, k):
    """Measurement ``name`` of MOSA k with ``source`` alone, rebuilt from the registry's
    couplings (tqpipe.physics.sources) and freshly generated streams, through the filter."""
    n = orb.sizes["time"]
    aa = phasemeter.from_taps(meas["phasemeter_filter_taps"].values, meas.attrs["laser_oversample"], FS)
    start = int(meas.attrs["cut_start"]) - aa.half_length
    sl = slice(start, start + meas.sizes["time"] + 2 * aa.half_length)
    rate = orb["ltt_rate"].sel(link=list(labels.LINKS)).values
    beat = beatnote_frequencies(section_defaults("instrument")["laser_offsets"], rate)
    acc = None
    for c in noise.SOURCES[source].couplings:
        if name not in c.into:
            continue
        label, chain = noise.instance_of(c.instance, labels.MOSAS[k])
        assert not chain, "delayed fs-rate couplings are not rebuilt here"
        key = (source, c.tag, label) if c.tag else (source, label)
        x = noise.generate(source, n, FS, None, noise.stream_rng(SEED, *key))[sl]
        if c.beatnote:
            x = beat[name.split("_")[0]][k][sl] * (WAVELENGTH * x)
        acc = add_term(acc, c.weight, x)
    return None if acc is None else aa.apply(acc[None])[0]


def test_measurements_are_exactly_the_registry_couplings(short):
    """Each fs-rate source alone: every measurement equals, bit for bit, the sum of the
    source's couplings (what the noise budget's analytic transfers read), and is exactly
    zero where the source has none. Clock and modulation also enter the sidebands through
    the timing term, which is not split per stream: their sidebands are only checked to be
    non-zero. (The lasers' physics-rate path is checked by the laser tests above.)"""
    orb, jit = short
    orb, jit = orb.isel(time=slice(0, 9000)), jit.isel(time=slice(0, 9000))
    for source in noise.SOURCES:
        if source == "laser":
            continue
        meas = measure(orb, jit, only(source))
        for name in noise.MEASUREMENTS:
            got = meas[name].values
            if source in ("clock", "modulation") and name.endswith("_sideband"):
                assert np.all(np.any(got != 0, axis=1)), (source, name)
                continue
            for k in range(6):
                want = _coupled(orb, meas, source, name, k)
                if want is None:
                    assert not np.any(got[k]), (source, name, k)
                else:
                    assert np.array_equal(got[k], want), (source, name, labels.MOSAS[k])


def test_a_new_source_is_one_registry_entry(short, monkeypatch):
    """A source added to the registry (with its defaults) is synthesised, enters exactly the
    measurements its couplings name, and has a budget case with an analytic model."""
    from tqpipe.physics.sources import Coupling, NoiseSource

    orb, jit = short
    orb, jit = orb.isel(time=slice(0, 9000)), jit.isel(time=slice(0, 9000))
    new = NoiseSource(name="fibre", long_name="test fibre noise", shape="nsf4", level=1e-12,
                      level_unit="m/Hz^1/2", native_unit="m", unit="m", integrations=0, scale=1.0,
                      f_knee=2e-3, labels=labels.MOSAS, reference="test",
                      couplings=(Coupling(("rfi_carrier", "rfi_sideband"), -2.0, "ik"),))
    monkeypatch.setitem(noise.SOURCES, "fibre", new)
    monkeypatch.setitem(noise.DEFAULT_CONFIG, "fibre", {"enabled": True, "level": 1e-12, "f_knee": 2e-3})
    meas = measure(orb, jit, only("fibre"))
    for name in noise.MEASUREMENTS:
        for k in range(6):
            want = _coupled(orb, meas, "fibre", name, k)
            got = meas[name].values[k]
            assert np.array_equal(got, want) if want is not None else not np.any(got), (name, k)
    cases = {c.name: c for c in budget._source_cases()}
    assert cases["fibre"].sources == ("fibre",) and cases["fibre"].analytic == "tdi"
    streams = budget.carrier_streams("fibre", np.array([1e-2]))
    assert [e for _, e in streams][:2] == [{"rfi_13": [(-2.0, ())]}, {"rfi_21": [(-2.0, ())]}]


def test_registry_rejects_a_coupling_it_cannot_place():
    from tqpipe.physics.sources import Coupling, NoiseSource

    with pytest.raises(ValueError, match="isi_carier"):
        Coupling(("isi_carier",))
    with pytest.raises(ValueError, match="instance"):
        Coupling(("isi_carrier",), instance="jk")
    with pytest.raises(ValueError, match="labels"):
        NoiseSource(name="x", long_name="x", shape="nsf4", level=1.0, level_unit="m", native_unit="m", unit="m",
                    integrations=0, scale=1.0, f_knee=None, labels=labels.MOSAS, reference="",
                    couplings=(Coupling(("isi_carrier",), instance="i"),))


def test_determinism(short):
    orb, jit = short
    a = measure(orb, jit, None, ttl=True)
    b = measure(orb, jit, None, ttl=True)
    for var in a.data_vars:
        assert np.array_equal(a[var].values, b[var].values), var
    assert a.attrs == b.attrs
    c = measure(orb, jit, only("readout_isi_carrier"), ttl=True, seed=SEED + 1)
    d = measure(orb, jit, only("readout_isi_carrier"), ttl=True)
    assert not np.array_equal(c["isi_carrier"].values, d["isi_carrier"].values)
    assert not np.array_equal(c["ttl_coefficients"].values, d["ttl_coefficients"].values)


@pytest.mark.slow  # seven instrument runs, each ~2.5 s of noise synthesis buffer
def test_runs_that_share_their_streams_get_the_bits_of_runs_of_their_own(short):
    """The noise budget's cases draw each stream once (``kept``): a run taking streams an earlier
    run left must write what it writes alone, and a stream of another level or seed is drawn
    anew, not taken."""
    orb, jit = short
    kept: dict = {}
    measure(orb, jit, None, True, SEED, kept)  # every stream and the lasers, left in kept
    runs = [(only("laser", "clock"), False, SEED),
            (only("readout_isi_carrier", readout_isi_carrier=3e-12), False, SEED),
            (only("readout_isi_carrier", "laser"), False, SEED + 1)]
    for ncfg, ttl, seed in runs:
        shared, own = measure(orb, jit, ncfg, ttl, seed, kept), measure(orb, jit, ncfg, ttl, seed)
        for var in own.data_vars:
            assert np.array_equal(shared[var].values, own[var].values), (ncfg, seed, var)
    kinds = {key[0] for key in kept}
    assert kinds == {"streams", "tagged", "lasers"}, kinds
    # two levels of the readout and two seeds of it and of the lasers: each its own entry
    assert sum(key[0] == "streams" and key[4] == "readout_isi_carrier" for key in kept) == 3
    assert sum(key[0] == "lasers" and key[4] for key in kept) == 2  # key[4]: the lasers on
    arrays = [x for v in kept.values() if isinstance(v, dict) for x in v.values()]
    arrays += [v for v in kept.values() if isinstance(v, np.ndarray)]
    assert arrays and not any(x.flags.writeable for x in arrays)


def test_bad_input_names_the_problem(short):
    orb, jit = short
    shifted = jit.assign_coords(time=jit["time"].values + 0.2)
    with pytest.raises(ValueError, match="jitter.*time grid"):
        measure(orb, shifted, only())
    with pytest.raises(ValueError, match="jitter.*time grid"):
        measure(orb, jit.isel(time=slice(0, -5)), only())
    with pytest.raises(ValueError, match="noise.lazer"):
        simulate_measurements(orb, jit, {"lazer": {"enabled": True}}, None, None, SEED)
    with pytest.raises(ValueError, match=r"noise\.readout_isi_carrier\.level"):
        simulate_measurements(orb, jit, {"readout_isi_carrier": {"level": -1e-12}}, None, None, SEED)
    with pytest.raises(ValueError, match="ttl.magnitude"):
        simulate_measurements(orb, jit, None, {"magnitude": -1e-3}, None, SEED)
    with pytest.raises(ValueError, match="drift_fractoin"):
        simulate_measurements(orb, jit, None, {"drift_fractoin": 0.1}, None, SEED)
    with pytest.raises(ValueError, match="laser_oversampel"):
        simulate_measurements(orb, jit, None, None, {"laser_oversampel": 4}, SEED)
    with pytest.raises(ValueError, match="modulation_frequency.right"):
        simulate_measurements(orb, jit, None, None, {"modulation_frequency": {"left": 2.4e9, "right": -1.0}}, SEED)
    with pytest.raises(ValueError, match="jitter.*dws_eta"):
        simulate_measurements(orb, jit.drop_vars("dws_eta"), only(), None, None, SEED)
    bad = jit.copy(deep=True)
    bad["dws_phi"][2, 10] = np.nan
    with pytest.raises(ValueError, match="dws_phi.*NaN"):
        simulate_measurements(orb, bad, only(), None, None, SEED)


# --------------------------------------------------------------------------- budget

def test_noise_budget_and_figure(short, tmp_path):
    """The budget machinery end to end on 1 h (shape, analytic models present where
    promised and agreeing with the simulation, figure written)."""
    from tqpipe.plots.budget import plot_noise_budget

    orb, jit = short
    ds = budget.noise_budget(orb, jit, None, SEED, duration=3600.0)
    assert ds["asd"].dims == ("case", "channel", "frequency")
    assert list(ds["case"].values) == list(budget.CASES)
    assert np.isfinite(ds["asd"].values).all() and (ds["asd"].values > 0).all()
    with_model = {"laser_bias", "clock_uncorrected", "readout", "optical", "testmass", "backlink"}
    for case in budget.CASES:
        has = np.isfinite(ds["analytic_asd"].sel(case=case).values).all()
        assert has == (case in with_model), case
    sel = (ds["frequency"] > 1e-2) & (ds["frequency"] < 0.8)
    for case in ("readout", "optical", "testmass", "backlink"):
        r = (ds["asd"] / ds["analytic_asd"]).sel(case=case, channel="X").where(sel, drop=True).values
        assert abs(np.median(r) - 1) < 0.2, (case, np.median(r))
    png = plot_noise_budget(ds, tmp_path / "budget.png")
    assert png.stat().st_size > 20_000
