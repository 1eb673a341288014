"""Clock-noise correction (``docs/clock.md``) on the clock/sideband toy, and the pipeline entry point."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from tqpipe import labels
from tqpipe.tdi import (ClockInputs, DelayModel, check_validity, clock_correction, evaluate, load_catalogue,
                        on_carriers, run_tdi, TdiSettings)
from tqpipe.testing import toy

FS = 5.0
N = int(3 * 3600 * FS)
CHANNELS = ("X", "C3_12_r1", "C3_14_r1", "C28_16_r1")
FMIN = 3e-4


def rng(*key):
    return np.random.default_rng(np.random.SeedSequence([99, *key]))


ZERO = staticmethod(lambda f: 0.0 * f)


@pytest.fixture(scope="module")
def base():
    ltt = toy.toy_delays(N, FS)
    return ltt, DelayModel(ltt, FS), load_catalogue()


def _inputs(freq, nu):
    return ClockInputs(isi_frequency=freq["isi"], rfi_frequency=freq["rfi"], tmi_frequency=freq["tmi"],
                       modulation_frequency=nu)


def _channels(cat, dm, meas, freq, nu, reduce_modulation):
    out = {}
    for name in CHANNELS:
        u, su = evaluate(on_carriers(cat[name]), meas, dm)
        c, sc = clock_correction(cat[name], meas, _inputs(freq, nu), dm, reduce_modulation=reduce_modulation)
        a, b = max(su.start, sc.start), min(su.stop, sc.stop)
        unc = u[a - su.start:b - su.start]
        out[name] = (unc, unc - c[a - sc.start:b - sc.start])
    return out


@pytest.fixture(scope="module")
def requirement(base):
    """0.3 pm/Hz^1/2 x NSF single-link noise in each eta, through the same channel code."""
    ltt, dm, cat = base
    r = rng(1)
    etas = {f"eta_{m}": toy.coloured_noise(lambda f: 0.3e-12 * toy.nsf(np.maximum(f, 1e-5)), N / FS, FS, r).sample()
            for m in labels.MOSAS}
    req = {}
    for name in CHANNELS:
        v, _ = evaluate(cat[name], etas, dm)
        req[name] = toy.residual_asd(v, FS, fmin=FMIN)
    return req


def test_every_catalogue_entry_passes_validity():
    cat = load_catalogue()
    report = {name: bool(check_validity(c)) for name, c in cat.items()}
    print("\nclock validity:", report)
    assert all(report.values())


@pytest.mark.slow
@pytest.mark.parametrize("doppler", [False, True])
def test_clock_only_is_removed(base, requirement, doppler):
    """USO noise on, modulation noise off.

    Constant beatnote frequencies: the correction is exact (corrected < 10 % of the
    requirement, uncorrected above).  Doppler-drifting beatnotes (~50 Hz/s): the clock correction's
    samplewise weighting leaves a drift term of ~1e-3 pm/Hz^1/2 at 1 mHz (its reference
    toy: 6e-4 pm) — measured and bounded here, reported against the requirement.
    """
    ltt, dm, cat = base
    freq = toy.default_frequency_plan(N, FS, ltt, drift=doppler)
    meas, freq, nu = toy.clock_measurements(ltt, FS, rng(2), freq=freq, modulation_asd=lambda f: 0.0 * f)
    res = _channels(cat, dm, meas, freq, nu, reduce_modulation=False)
    for name, (unc, cor) in res.items():
        f, req = requirement[name]
        _, au = toy.residual_asd(unc, FS, fmin=FMIN)
        _, ac = toy.residual_asd(cor, FS, fmin=FMIN)
        k = np.argmin(np.abs(f - 1e-3))
        print(f"\n{name} doppler={doppler}: clock only: max corrected/req = {np.max(ac / req):.2e} "
              f"(at {f[np.argmax(ac / req)]:.2g} Hz), max uncorrected/req = {np.max(au / req):.2e}, "
              f"max corrected/uncorrected = {np.max(ac / au):.1e}, corrected at 1 mHz {ac[k] * 1e12:.1e} pm")
        if name != "C28_16_r1":  # C28^16 suppresses clock noise like laser noise: tiny even uncorrected
            assert np.max(au / req) > 1.0, name
        if doppler:
            assert ac[k] < 3e-15, name
            if name != "C28_16_r1":
                assert np.max(ac / au) < 3e-3, name
        else:
            assert np.max(ac / req) < 0.1, name


@pytest.mark.slow
def test_clock_plus_modulation_reaches_the_modulation_floor(base, requirement):
    """Paper levels (USO 7e-14/sqrt(f), modulation 2.7e-14 NSF): the corrected channel equals the
    modulation-noise floor (same toy with the USOs switched off) — the clock is gone."""
    ltt, dm, cat = base
    full, freq, nu = toy.clock_measurements(ltt, FS, rng(3))
    mod_only, _, _ = toy.clock_measurements(ltt, FS, rng(3), uso_asd=lambda f: 0.0 * f)
    for reduce in (False, True):
        r_full = _channels(cat, dm, full, freq, nu, reduce)
        r_mod = _channels(cat, dm, mod_only, freq, nu, reduce)
        for name in CHANNELS:
            f, req = requirement[name]
            _, au = toy.residual_asd(r_full[name][0], FS, fmin=FMIN)
            _, ac = toy.residual_asd(r_full[name][1], FS, fmin=FMIN)
            _, am = toy.residual_asd(r_mod[name][1], FS, fmin=FMIN)
            k = np.argmin(np.abs(f - 0.1))
            print(f"\n{name} reduce_modulation={reduce}: corrected/req max {np.max(ac / req):.2f} "
                  f"(at 0.1 Hz: {ac[k] * 1e12:.3g} vs req {req[k] * 1e12:.3g} pm), uncorrected/req max "
                  f"{np.max(au / req):.2f}; corrected/floor in [{np.min(ac / am):.3f}, {np.max(ac / am):.3f}]")
            np.testing.assert_allclose(ac, am, rtol=0.2)
            if reduce and name != "C28_16_r1":
                band = f > 1e-3
                assert np.all(ac[band] < au[band]), name


@pytest.mark.slow
def test_clock_correction_mistakes_are_detected(base):
    """docs/clock.md: dropping the RFI beatnote terms (alpha = a, beta = 0) breaks the correction."""
    ltt, dm, cat = base
    freq = toy.default_frequency_plan(N, FS, ltt, drift=False)
    meas, freq, nu = toy.clock_measurements(ltt, FS, rng(4), freq=freq, modulation_asd=lambda f: 0.0 * f)
    X = cat["X"]
    u, su = evaluate(on_carriers(X), meas, dm)
    good, sg = clock_correction(X, meas, _inputs(freq, nu), dm)
    no_rfi = dict(freq, rfi=np.zeros_like(freq["rfi"]), tmi=np.zeros_like(freq["tmi"]))
    bad, sb = clock_correction(X, meas, _inputs(no_rfi, nu), dm)
    a, b = max(su.start, sg.start), min(su.stop, sg.stop)
    unc = u[a - su.start:b - su.start]
    _, au = toy.residual_asd(unc, FS, fmin=FMIN)
    _, ag = toy.residual_asd(unc - good[a - sg.start:b - sg.start], FS, fmin=FMIN)
    _, ab = toy.residual_asd(unc - bad[a - sb.start:b - sb.start], FS, fmin=FMIN)
    print(f"\nX clock-only max residual/uncorrected: {np.max(ag / au):.1e} (correct), "
          f"{np.max(ab / au):.2f} (RFI beatnote terms dropped)")
    assert np.max(ag / au) < 1e-6
    assert np.max(ab / au) > 0.1


def _dataset(meas, freq, nu, with_clock=True):
    t = np.arange(N) / FS
    coords = {"mosa": list(labels.MOSAS), "time": t}
    data = {}
    for kind, var in (("isi", "isi_carrier"), ("tmi", "tmi_carrier"), ("rfi", "rfi_carrier")):
        data[var] = (("mosa", "time"), np.stack([meas[f"{kind}_{m}"] for m in labels.MOSAS]), {"units": "m"})
    if with_clock:
        data["isi_sideband"] = (("mosa", "time"), np.stack([meas[f"isi_sb_{m}"] for m in labels.MOSAS]), {"units": "m"})
        data["rfi_sideband"] = (("mosa", "time"), np.stack([meas[f"rfi_sb_{m}"] for m in labels.MOSAS]), {"units": "m"})
        data["isi_beatnote_frequency"] = (("mosa", "time"), freq["isi"], {"units": "Hz"})
        data["rfi_beatnote_frequency"] = (("mosa", "time"), freq["rfi"], {"units": "Hz"})
        data["tmi_beatnote_frequency"] = (("mosa", "time"), freq["tmi"], {"units": "Hz"})
        data["modulation_frequency"] = (("mosa",), np.array([nu[m] for m in labels.MOSAS]), {"units": "Hz"})
    return xr.Dataset(data, coords=coords)


def test_run_tdi_dataset(base):
    ltt, dm, cat = base
    meas, freq, nu = toy.clock_measurements(ltt[:, :N], FS, rng(5), with_lasers=True)
    ds = _dataset(meas, freq, nu)
    out = run_tdi(ds, ltt, FS, channels=("X", "C3_14_r2"), settings=TdiSettings(order=31))
    assert out["tdi"].dims == ("channel", "time") and list(out["channel"].values) == ["X", "C3_14_r2"]
    s, e = out.attrs["valid_start_index"], out.attrs["valid_stop_index"]
    np.testing.assert_array_equal(out["time"].values, ds["time"].values[s:e])
    assert out.attrs["clock_correction"] == "applied" and out["tdi"].attrs["units"] == "m"
    assert np.all(np.isfinite(out["tdi"].values))
    assert not np.array_equal(out["tdi"].values, out["tdi_uncorrected"].values)
    # same numbers as the library calls
    u, su = evaluate(on_carriers(cat["X"]), meas, dm)
    np.testing.assert_allclose(out["tdi_uncorrected"].sel(channel="X").values, u[s - su.start:e - su.start],
                               rtol=0, atol=1e-20)
    # no sideband inputs: auto -> not applied; on -> error naming what is missing
    plain = _dataset(meas, freq, nu, with_clock=False)
    out2 = run_tdi(plain, ltt, FS, channels=("X",))
    assert out2.attrs["clock_correction"].startswith("not applied")
    np.testing.assert_array_equal(out2["tdi"].values, out2["tdi_uncorrected"].values)
    with pytest.raises(ValueError, match="isi_sideband"):
        run_tdi(plain, ltt, FS, channels=("X",), settings=TdiSettings(clock_correction="on"))
    with pytest.raises(ValueError, match="unknown TDI channels"):
        run_tdi(plain, ltt, FS, channels=("nope",))
    with pytest.raises(ValueError, match=r"ltt must be shaped \(6, "):
        run_tdi(plain, ltt[:, :-1], FS, channels=("X",))
