"""Tests of tqpipe.physics.noise: spectra against the models, seeding, independence, bad input.

ASD estimation. The noises span up to 15 decades of PSD over 1e-4–2 Hz (laser phase: f^-6
below 4 mHz), far beyond the leakage floor of a Hann window, so each series is pre-whitened
by k first differences (k chosen from the model's steepest slope so that the differenced PSD
slope stays within ±2), a Welch PSD is taken with, per log-spaced bin, the shortest segment
whose resolution is ≤ 1/8 of the bin's lower edge (long segments at 1e-4 Hz, many averages
at 1 Hz), and in each bin the *ratio* estimate/model (model × |2 sin(π f/fs)|^2k) is averaged
over the Welch frequencies inside it. Averaging the ratio rather than comparing a bin mean
with the model at the bin centre removes the in-bin slope bias (~3 % in ASD at 5 bins per
decade for a slope of ±2).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from tqpipe.physics import noise
from tqpipe.constants import WAVELENGTH

FS = 5.0
DAY = 432_000           # 1 day at 5 Hz
SEED = 20240607


# ----------------------------------------------------------------------------- helpers

def n_differences(model, f_lo: float, f_hi: float) -> int:
    """Differences needed so that the steepest red PSD slope of ``model`` becomes >= -2."""
    f = np.geomspace(f_lo, f_hi, 400)
    slope = np.gradient(np.log(model(f) ** 2), np.log(f))
    return max(0, math.ceil((-slope.min() - 2.0) / 2.0 - 1e-9))


def asd_ratio_bins(x, fs, model, f_lo=1e-4, f_hi=2.0, bins_per_decade=5, resolution=8):
    """(f_centre, ASD ratio estimate/model, sigma of the ratio) on log-spaced bins."""
    k = n_differences(model, f_lo, f_hi)
    y = np.diff(x, k) if k else np.asarray(x)
    n = y.size
    nbins = int(round(bins_per_decade * math.log10(f_hi / f_lo)))
    edges = np.geomspace(f_lo, f_hi, nbins + 1)
    welch = {}
    fc, ratio, sigma = [], [], []
    for lo, hi in zip(edges[:-1], edges[1:]):
        nseg = n
        while nseg % 2 == 0 and fs / (nseg // 2) <= lo / resolution:
            nseg //= 2
        assert fs / nseg <= lo / resolution, f"series too short to resolve {lo:.2e} Hz"
        if nseg not in welch:
            welch[nseg] = signal.welch(y, fs=fs, window="hann", nperseg=nseg,
                                       noverlap=nseg // 2, detrend="linear")
        f, p = welch[nseg]
        sel = (f >= lo) & (f < hi)
        fk = f[sel]
        expected = model(fk) ** 2 * (2.0 * np.sin(np.pi * fk / fs)) ** (2 * k)
        fc.append(math.sqrt(lo * hi))
        ratio.append(math.sqrt(np.mean(p[sel] / expected)))
        # relative sigma of the PSD mean (chi^2 with 2·nfreq·nseg dof) used as a generous
        # bound on the ASD ratio (whose sigma is half of it for independent ordinates)
        nseg_avg = max(1, 2 * (n // nseg) - 1)
        sigma.append(1.0 / math.sqrt(sel.sum() * nseg_avg))
    return np.array(fc), np.array(ratio), np.array(sigma)


def check_spectrum(x, fs, model, f_lo=1e-4, f_hi=2.0, label=""):
    f, r, s = asd_ratio_bins(x, fs, model, f_lo, f_hi)
    med = float(np.median(r))
    assert abs(med - 1.0) < 0.10, f"{label}: median ASD ratio {med:.3f} not within 10 % of 1"
    z = np.abs(np.log(r)) / s
    worst = int(np.argmax(z))
    assert z[worst] < 5.0, (f"{label}: bin at {f[worst]:.2e} Hz has ASD ratio {r[worst]:.3f}, "
                            f"{z[worst]:.1f} sigma (sigma {s[worst]:.3f}) from the model")
    return med


# ----------------------------------------------------------------------------- spectra

@pytest.mark.parametrize("name", list(noise.SOURCES))
def test_asd_matches_model(name):
    """1 day at 5 Hz: ASD within 10 % of asd_model (median over 1e-4–2 Hz), every bin
    within 5 sigma of its Welch scatter."""
    x = noise.generate(name, DAY, FS, rng=noise.stream_rng(SEED, name, "12"))
    assert x.dtype == np.float64 and x.shape == (DAY,)
    assert np.all(np.isfinite(x))
    check_spectrum(x, FS, lambda f: noise.asd_model(name, f), label=name)


@pytest.mark.parametrize("name", [s for s, src in noise.SOURCES.items() if src.integrations])
def test_native_asd_matches_model(name):
    x = noise.generate_native(name, DAY, FS, rng=noise.stream_rng(SEED, name, "native"))
    check_spectrum(x, FS, lambda f: noise.asd_native(name, f), label=f"{name} (native)")


@pytest.mark.parametrize("name", ["laser", "clock", "testmass"])
@pytest.mark.parametrize("n, f_lo", [(36_000, 2e-3), (1_296_000, 1e-4)], ids=["2h", "3d"])
def test_other_durations(name, n, f_lo):
    x = noise.generate(name, n, FS, rng=noise.stream_rng(SEED, name, str(n)))
    assert x.shape == (n,) and np.all(np.isfinite(x))
    check_spectrum(x, FS, lambda f: noise.asd_model(name, f), f_lo=f_lo, label=f"{name}, n={n}")


def test_nondefault_level_fmin_knee_and_rate():
    """Levels, f_min, f_knee and fs are really used (not the defaults)."""
    kw = dict(level=3.0, f_min=1e-3, f_knee=2e-2)
    fs = 2.0
    x = noise.generate("readout_isi_carrier", 200_000, fs, rng=noise.stream_rng(1, "a"), **kw)
    check_spectrum(x, fs, lambda f: noise.asd_model("readout_isi_carrier", f, **kw),
                   f_lo=1e-3, f_hi=0.9, label="custom")
    # and the model differs from the default one by much more than the tolerance there
    f = np.array([1e-3, 1e-2, 0.5])
    assert np.all(np.abs(noise.asd_model("readout_isi_carrier", f, **kw)
                         / noise.asd_model("readout_isi_carrier", f) - 1) > 1.0)


# ----------------------------------------------------------------------------- models

def test_models_against_paper_formulas():
    """Spot values far above f_min (1e-9 Hz here), where flattening is below 1e-10 relative."""
    f = np.array([1e-3, 1e-2, 1.0])
    nsf = np.sqrt(1 + (4e-3 / f) ** 4)
    cases = {
        "laser": WAVELENGTH * 30.0 * nsf / (2 * np.pi * f),
        "clock": 7e-14 * np.sqrt(1.0 / f) / (2 * np.pi * f),
        "modulation": 2.7e-14 * nsf / (2 * np.pi * f),
        "optical": 0.2e-12 * nsf,
        "readout_isi_carrier": 0.50e-12 * nsf, "readout_tmi_carrier": 0.15e-12 * nsf,
        "readout_rfi_carrier": 0.15e-12 * nsf, "readout_isi_sideband": 7.15e-12 * nsf,
        "readout_tmi_sideband": 2.20e-12 * nsf, "readout_rfi_sideband": 2.20e-12 * nsf,
        "testmass": 1e-15 * np.sqrt(1 + (1e-4 / f) ** 2) / (2 * np.pi * f) ** 2,
        "backlink": 3e-12 * np.sqrt(1 + (2e-3 / f) ** 4),
    }
    assert set(cases) == set(noise.SOURCES)
    for name, expected in cases.items():
        np.testing.assert_allclose(noise.asd_model(name, f, f_min=1e-9), expected, rtol=1e-10,
                                   err_msg=name)
    native = {"laser": 30.0 * nsf, "clock": 7e-14 / np.sqrt(f), "modulation": 2.7e-14 * nsf,
              "testmass": 1e-15 * np.sqrt(1 + (1e-4 / f) ** 2)}
    for name, expected in native.items():
        np.testing.assert_allclose(noise.asd_native(name, f, f_min=1e-9), expected, rtol=1e-10,
                                   err_msg=name)


@pytest.mark.parametrize("name", list(noise.SOURCES))
def test_models_flatten_below_f_min(name):
    f = np.array([0.0, 1e-8, 1e-7])
    for f_min in (1e-5, 1e-4):
        a = noise.asd_model(name, f, f_min=f_min)
        assert np.all(np.isfinite(a)) and np.all(a > 0)
        np.testing.assert_allclose(a, a[0], rtol=1e-3)   # plateau
        # and it is red: larger at f_min/10 than at 100 f_min
        assert noise.asd_model(name, 10 * f_min, f_min=f_min) < a[0]


# ----------------------------------------------------------------------------- wrap-around

def _model_autocovariance(name, fs, f_min, lags):
    """R(τ) = ∫_0^{fs/2} S(f) cos(2π f τ) df on a fine grid (band-limited model)."""
    m = 2**21
    f = np.linspace(0.0, fs / 2, m + 1)
    s = noise.asd_model(name, f, f_min=f_min) ** 2
    w = np.full(f.size, f[1]); w[[0, -1]] /= 2            # trapezoid weights
    return np.array([np.sum(w * s * np.cos(2 * np.pi * f * tau)) for tau in lags])


@pytest.mark.parametrize("name, f_min, n", [("laser", 2e-3, 2000), ("laser", 1e-3, 100),
                                           ("clock", 1e-3, 100)])
def test_no_periodic_wraparound_and_right_variance(name, f_min, n):
    """Ensemble of red series: the variance of a sample and the covariance between the first
    and last sample match the model autocovariance. A plain (unpadded) FFT series is periodic,
    so its first and last samples would be almost perfectly correlated; a buffer that is
    short against the correlation time 1/(2π f_min) (n = 100 samples = 20 s here) misses
    the low-frequency power and gets the variance wrong."""
    m = 400
    x = np.array([noise.generate(name, n, FS, f_min=f_min, rng=noise.stream_rng(SEED, "ens", str(i)))
                  for i in range(m)])
    r0, rn = _model_autocovariance(name, FS, f_min, [0.0, (n - 1) / FS])
    rho_model = rn / r0
    var0 = x[:, 0].var()
    rho = np.corrcoef(x[:, 0], x[:, -1])[0, 1]
    assert abs(var0 / r0 - 1) < 5 * math.sqrt(2 / m), f"variance {var0:.3g} vs model {r0:.3g}"
    assert abs(rho - rho_model) < 5 * (1 - rho_model**2) / math.sqrt(m), (rho, rho_model)
    if n * 2 * np.pi * f_min / FS > 1:  # long series: the ends must decorrelate
        assert rho_model < 0.6  # sensitive: a periodic series would give rho ≈ 1
        one_step = np.corrcoef(x[:, 0], x[:, 1])[0, 1]
        assert one_step > 0.99 and rho < one_step - 0.3


# ----------------------------------------------------------------------------- units link

def test_generated_is_integral_of_native():
    """Same rng state: generate is the native series through the leaky integrator
    H(f) = WAVELENGTH / (2π (f_min + i f)) — checked with the cross-spectral transfer function
    and the coherence (both pre-whitened by the same double difference, which cancels in H)."""
    n = 20_000
    nat = np.diff(noise.generate_native("laser", n, FS, rng=noise.stream_rng(3, "x")), 2)
    same = np.diff(noise.generate("laser", n, FS, rng=noise.stream_rng(3, "x")), 2)
    other = np.diff(noise.generate("laser", n, FS, rng=noise.stream_rng(4, "x")), 2)
    f, pxx = signal.welch(nat, fs=FS, nperseg=2000)
    _, pxy = signal.csd(nat, same, fs=FS, nperseg=2000)
    _, coh = signal.coherence(nat, same, fs=FS, nperseg=2000)
    _, coh_other = signal.coherence(nat, other, fs=FS, nperseg=2000)
    sel = (f >= 1e-2) & (f <= 2.0)
    h = (pxy / pxx)[sel] / (WAVELENGTH / (2 * np.pi * (noise.F_MIN + 1j * f[sel])))
    assert np.median(coh[sel]) > 0.999 and coh[sel].min() > 0.95
    assert abs(np.median(np.abs(h)) - 1) < 0.01
    assert np.median(np.abs(np.angle(h))) < 0.01
    assert np.median(coh_other[sel]) < 0.1


# ----------------------------------------------------------------------------- seeding

def test_registry_and_schema_name_the_same_sources():
    """The registry (tqpipe.physics.sources) and the schema's ``noise:`` defaults list the
    same sources, each with an f_knee default exactly when its shape has a knee."""
    schema = noise.DEFAULT_CONFIG
    assert set(schema) - {"f_min"} == set(noise.SOURCES)
    for name, src in noise.SOURCES.items():
        assert set(schema[name]) == {"enabled", "level"} | ({"f_knee"} if src.shape != "flicker" else set()), name
        assert (src.f_knee is None) == (src.shape == "flicker"), name


def test_determinism():
    a = noise.generate("clock", 10_000, FS, rng=noise.stream_rng(7, "clock", "1"))
    b = noise.generate("clock", 10_000, FS, rng=noise.stream_rng(7, "clock", "1"))
    c = noise.generate("clock", 10_000, FS, rng=noise.stream_rng(8, "clock", "1"))
    d = noise.generate("clock", 10_000, FS, rng=noise.stream_rng(7, "clock", "2"))
    assert np.array_equal(a, b)
    for e in (c, d):
        assert np.max(np.abs(a - e)) > 0.1 * np.max(np.abs(a))
    s1 = noise.generate_all(5_000, FS, 11)
    s2 = noise.generate_all(5_000, FS, 11, workers=2)
    assert s1.keys() == s2.keys() == noise.SOURCES.keys()
    for name in s1:
        assert s1[name].keys() == set(noise.SOURCES[name].labels)
        for label in s1[name]:
            assert np.array_equal(s1[name][label], s2[name][label]), (name, label)
    # generate_all's stream (source, label) is generate with stream_rng(seed, source, label)
    one = noise.generate("readout_tmi_sideband", 5_000, FS,
                         rng=noise.stream_rng(11, "readout_tmi_sideband", "32"))
    assert np.array_equal(one, s1["readout_tmi_sideband"]["32"])


def test_streams_are_independent():
    # f_min = 1e-3 Hz keeps the padded buffers short (the keying does not depend on it)
    n, base = 4_000, {"f_min": 1e-3}
    ref = noise.generate_all(n, FS, 5, config=base)
    # distinct streams are uncorrelated: compare third differences (red trends removed);
    # the sample correlation of two independent MA(3) series has sigma sqrt(2.31/n)
    flat = np.array([np.diff(v, 3) for src in ref.values() for v in src.values()])
    assert flat.shape[0] == sum(len(s.labels) for s in noise.SOURCES.values()) == 69
    c = np.corrcoef(flat)
    off = np.abs(c[~np.eye(len(flat), dtype=bool)])
    assert np.max(off) < 6 * math.sqrt(2.31 / n)
    # switching one source off, changing another's level, or requesting a subset leaves
    # every other stream bit-identical
    variants = [
        noise.generate_all(n, FS, 5, config={**base, "laser": {"enabled": False}}),
        noise.generate_all(n, FS, 5, config={**base, "clock": {"level": 1e-13},
                                             "optical": {"enabled": False}}),
        noise.generate_all(n, FS, 5, config=base, sources=["backlink", "readout_isi_carrier"]),
    ]
    assert "laser" not in variants[0]
    assert "optical" not in variants[1]
    assert set(variants[2]) == {"backlink", "readout_isi_carrier"}
    for var in variants:
        for name, streams in var.items():
            for label, x in streams.items():
                if name == "clock" and var is variants[1]:
                    scaled = ref[name][label] * (1e-13 / 7e-14)
                    # a level scales the transfer function: equal up to rounding of the series' scale
                    np.testing.assert_allclose(x, scaled, rtol=1e-12, atol=1e-12 * np.abs(scaled).max())
                else:
                    assert np.array_equal(x, ref[name][label]), (name, label)


def test_stream_rng_is_exported_and_keyed_by_names():
    g1 = noise.stream_rng(1, "laser", "12").standard_normal(4)
    g2 = noise.stream_rng(1, "laser", "13").standard_normal(4)
    g3 = noise.stream_rng(1, "12", "laser").standard_normal(4)
    g4 = noise.stream_rng(1, "laser", "12").standard_normal(4)
    assert np.array_equal(g1, g4)
    assert not np.array_equal(g1, g2) and not np.array_equal(g1, g3)


# ----------------------------------------------------------------------------- config

def test_config_defaults_and_merge():
    cfg = noise.resolve_config()
    assert cfg == noise.DEFAULT_CONFIG
    assert cfg["f_min"] == 1e-5 and cfg["laser"] == {"enabled": True, "level": 30.0, "f_knee": 4e-3}
    assert cfg["clock"] == {"enabled": True, "level": 7e-14}
    cfg2 = noise.resolve_config({"f_min": 2e-5, "backlink": {"level": 1e-12}})
    assert cfg2["f_min"] == 2e-5 and cfg2["backlink"] == {"enabled": True, "level": 1e-12, "f_knee": 2e-3}
    assert noise.DEFAULT_CONFIG["backlink"]["level"] == 3e-12        # defaults not mutated


def test_odd_buffer_length_normalisation():
    """next_fast_len may return an odd length (no Nyquist bin): white unit PSD has variance
    fs/2 either way (exercises the internal realisation for both parities)."""
    fs = 4.0
    for big_n in (99_225, 99_226):                       # 3^4·5^2·7^2 (odd) and even
        m = big_n // 2 + 1
        transfer = np.full(m, math.sqrt(big_n * fs * 1.0 / 4.0))
        x = noise._realise(transfer, big_n, big_n, noise.stream_rng(9, "odd", str(big_n)))
        assert abs(x.var() / (fs / 2) - 1) < 5 * math.sqrt(2 / big_n), (big_n, x.var())


def test_zero_level_gives_zeros():
    x = noise.generate("optical", 100, FS, level=0.0, rng=noise.stream_rng(1, "z"))
    assert np.array_equal(x, np.zeros(100))


# ----------------------------------------------------------------------------- bad input

def _rng():
    return noise.stream_rng(0, "bad")


@pytest.mark.parametrize("call, match", [
    (lambda: noise.generate("laser", 100, FS, level=-1.0, rng=_rng()), r"noise\.laser\.level must be >= 0"),
    (lambda: noise.generate("laser", 100, FS, level=float("nan"), rng=_rng()), r"noise\.laser\.level must be finite"),
    (lambda: noise.generate("laser", 100, FS, level=float("inf"), rng=_rng()), r"noise\.laser\.level must be finite"),
    (lambda: noise.generate("laser", 1, FS, rng=_rng()), r"n must be >= 2, got 1"),
    (lambda: noise.generate("laser", 0, FS, rng=_rng()), r"n must be >= 2"),
    (lambda: noise.generate("laser", 10.5, FS, rng=_rng()), r"n must be an integer"),
    (lambda: noise.generate("lazer", 100, FS, rng=_rng()), r"unknown noise source 'lazer'"),
    (lambda: noise.asd_model("nope", [1.0]), r"unknown noise source 'nope'"),
    (lambda: noise.generate("laser", 100, 0.0, rng=_rng()), r"sampling rate fs must be > 0"),
    (lambda: noise.generate("laser", 100, float("nan"), rng=_rng()), r"sampling rate fs must be finite"),
    (lambda: noise.generate("laser", 100, FS, f_min=0.0, rng=_rng()), r"noise\.f_min must be > 0"),
    (lambda: noise.generate("laser", 100, FS, f_min=float("inf"), rng=_rng()), r"noise\.f_min must be finite"),
    (lambda: noise.generate("laser", 100, FS, f_knee=-1e-3, rng=_rng()), r"noise\.laser\.f_knee must be >= 0"),
    (lambda: noise.generate("clock", 100, FS, f_knee=1e-3, rng=_rng()), r"'clock' has no f_knee"),
    (lambda: noise.generate("laser", 100, FS), r"needs an explicit rng"),
    (lambda: noise.generate("laser", 100, FS, rng=np.random.RandomState(0)), r"rng must be a numpy\.random\.Generator"),
    (lambda: noise.asd_model("laser", [1.0, float("nan")]), r"frequency array contains NaN or inf"),
    (lambda: noise.asd_model("laser", [-1.0]), r"frequencies must be >= 0"),
    (lambda: noise.resolve_config({"lasr": {"level": 1.0}}), r"unknown key noise\.lasr"),
    (lambda: noise.resolve_config({"laser": {"levl": 1.0}}), r"unknown key noise\.laser\.levl"),
    (lambda: noise.resolve_config({"laser": {"enabled": "yes"}}), r"noise\.laser\.enabled must be true or false"),
    (lambda: noise.resolve_config({"testmass": {"level": -2.0}}), r"noise\.testmass\.level must be >= 0"),
    (lambda: noise.resolve_config({"f_min": float("nan")}), r"noise\.f_min must be finite"),
    (lambda: noise.generate_all(100, FS, 1, sources=["laser", "bogus"]), r"unknown noise source 'bogus'"),
    (lambda: noise.generate_all(100, FS, 1, workers=0), r"workers must be a positive integer"),
    (lambda: noise.generate_all(100, FS, -1), r"seed must be a non-negative integer"),
])
def test_bad_input_raises_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()
