"""Instrumental noise synthesis (``docs/stages.md``; paper section "TDI setup").

Every noise source (registered in :mod:`tqpipe.physics.sources`, re-exported here) has

* an ASD model in its *native* unit (:func:`asd_native`: laser frequency in Hz, USO and
  sideband-modulation fractional frequency (dimensionless), test-mass acceleration in m/s²,
  optical, readout and backlink displacement in m), and
* an ASD model of the *generated* quantity (:func:`asd_model`), which is what
  :func:`generate` returns: interferometric noises as phase in optical path length (m),
  clock and modulation noise as timing deviation (s).

Conversions (project-wide units, ``docs/conventions.md``):

====================  ====================  ===================================================
source                native                generated (``asd_model``/``generate``)
====================  ====================  ===================================================
laser                 δν, Hz                phase, m:  WAVELENGTH·∫δν dt
clock                 y = δν/ν, 1           timing q, s:  ∫y dt
modulation            y_M, 1                timing jitter M, s:  ∫y_M dt
optical, readout_*,   displacement, m       same, m
backlink
testmass              acceleration, m/s²    displacement, m:  ∬a dt²
====================  ====================  ===================================================

Low-frequency flattening. Every 1/f factor of a model is evaluated at
``f̃ = sqrt(f² + f_min²)`` instead of f, so each red power law ends in a plateau below
``f_min`` (a pole at f_min, i.e. the Lorentzian ``1/(f² + f_min²)`` in the PSD), and each
integral is a leaky integrator ``H(f) = 1/(2π (f_min + i f))`` with ``|H| = 1/(2π f̃)``.
Variances, and with them the laser/clock dynamic range, stay finite.

Synthesis method: frequency-domain Gaussian synthesis (Timmer & König 1995, A&A 300, 707) on
a padded buffer. For each stream we draw independent complex Gaussian Fourier coefficients
(real at DC and Nyquist) for a buffer of length ``N ≥ n + max(n, N_decay)``, scale bin k by
``sqrt(N·fs·S(f_k)/4)`` with S the one-sided model PSD, inverse-rFFT, and keep the first n
samples. The FFT realisation is exactly Gaussian and circular-stationary with the model
spectrum at every Fourier frequency up to Nyquist; the circularity (the wrap-around that makes
a plain FFT series periodic, i.e. its end correlated with its start) is removed by the padding:
the kept n samples never see the wrap because the buffer is longer than n by at least the
duration, and by at least ``N_decay = PAD_EFOLDS/(2π f_min)`` seconds over which the most
strongly correlated (triple-pole) spectrum decorrelates to < 4e-4. Why not cascaded IIR
filters as lisainstrument does: lisainstrument streams data in chunks and needs causal
filters; we hold whole series in memory. FFT shaping follows any model exactly (the USO's
1/sqrt(f) flicker needs a pole/zero ladder approximation as an IIR; bilinear-transform
filters deviate near Nyquist), and the series is stationary from the first sample (a pole at
1e-5 Hz has a 16,000 s time constant, so an IIR chain needs a long burn-in or an exact
steady-state start). Cost is one irFFT of length N per stream.

Seeding (``docs/conventions.md``): :func:`stream_rng` (``tqpipe.rng``) gives each stream its own
generator keyed by the root seed and stable names, e.g. ``stream_rng(seed, "laser", "12")``;
:func:`generate_all` uses exactly ``(source, label)``. Adding, removing or disabling a source
never changes another stream.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
import scipy.fft

from tqpipe.config import section_defaults
from tqpipe.rng import stream_rng

from .sources import INSTANCES, MEASUREMENTS, SOURCES, Coupling, NoiseSource, instance_of

__all__ = [
    "F_MIN",
    "PAD_EFOLDS",
    "MEASUREMENTS",
    "INSTANCES",
    "Coupling",
    "instance_of",
    "NoiseSource",
    "SOURCES",
    "DEFAULT_CONFIG",
    "stream_rng",
    "nsf",
    "asd_native",
    "asd_model",
    "generate",
    "generate_native",
    "generate_shape",
    "SHAPES",
    "pad_length",
    "resolve_config",
    "generate_all",
]

#: the ``noise:`` section's defaults, from the schema (the only place they are written)
_SCHEMA = section_defaults("noise")
#: default flattening frequency of every red spectrum (Hz) [noise.f_min]
F_MIN = float(_SCHEMA["f_min"])
#: e-folds 2π f_min τ of the padding beyond the kept samples (fixed; see module docstring)
PAD_EFOLDS = 12.0
#: knee of the paper's noise shape function NSF(f) = sqrt(1 + (4 mHz/f)^4): part of the
#: function's definition (the sources' configurable f_knee default to it in the schema)
NSF_KNEE = 4.0e-3


#: the ``noise:`` config section with its defaults (the schema's)
DEFAULT_CONFIG: dict[str, Any] = section_defaults("noise")


# --------------------------------------------------------------------------- validation

def _source(name: str) -> NoiseSource:
    if not isinstance(name, str) or name not in SOURCES:
        raise ValueError(f"unknown noise source {name!r}; expected one of {sorted(SOURCES)}")
    return SOURCES[name]


def _finite_number(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{what} must be a real number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{what} must be finite, got {value!r}")
    return value


def _check_level(level: Any, name: str) -> float:
    level = _finite_number(level, f"noise.{name}.level")
    if level < 0:
        raise ValueError(f"noise.{name}.level must be >= 0, got {level!r}")
    return level


def _check_f_min(f_min: Any) -> float:
    f_min = _finite_number(f_min, "noise.f_min")
    if f_min <= 0:
        raise ValueError(f"noise.f_min must be > 0 (it keeps red spectra finite), got {f_min!r}")
    return f_min


def _check_f_knee(src: NoiseSource, f_knee: Any) -> float | None:
    if src.f_knee is None:
        if f_knee is not None:
            raise ValueError(f"noise source {src.name!r} has no f_knee parameter (shape {src.shape!r})")
        return None
    if f_knee is None:
        return src.f_knee
    f_knee = _finite_number(f_knee, f"noise.{src.name}.f_knee")
    if f_knee < 0:
        raise ValueError(f"noise.{src.name}.f_knee must be >= 0, got {f_knee!r}")
    return f_knee


def _check_frequencies(f: Any) -> np.ndarray:
    f = np.asarray(f, dtype=float)
    if not np.all(np.isfinite(f)):
        raise ValueError("frequency array contains NaN or inf")
    if np.any(f < 0):
        raise ValueError(f"frequencies must be >= 0, got minimum {f.min()!r}")
    return f


def _check_n_fs(n: Any, fs: Any) -> tuple[int, float]:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise ValueError(f"number of samples n must be an integer, got {n!r}")
    n = int(n)
    if n < 2:
        raise ValueError(f"number of samples n must be >= 2, got {n}")
    fs = _finite_number(fs, "sampling rate fs")
    if fs <= 0:
        raise ValueError(f"sampling rate fs must be > 0, got {fs!r}")
    return n, fs


# --------------------------------------------------------------------------- models

def nsf(f: Any, f_knee: float = NSF_KNEE, f_min: float = F_MIN) -> np.ndarray:
    """Paper's noise shape function sqrt(1 + (f_knee/f̃)^4), f̃ = sqrt(f² + f_min²)."""
    f = _check_frequencies(f)
    f_min = _check_f_min(f_min)
    ft2 = f * f + f_min * f_min
    return np.sqrt(1.0 + f_knee**4 / (ft2 * ft2))


#: the spectral shapes of :class:`NoiseSource` (what :func:`generate_shape` also takes)
SHAPES: tuple[str, ...] = ("nsf4", "nsf2", "flicker")


def _shape(src: NoiseSource | str, ft2: np.ndarray, f_knee: float | None) -> np.ndarray:
    """Native ASD shape (dimensionless) as a function of f̃² = f² + f_min²."""
    shape = src if isinstance(src, str) else src.shape
    if shape == "nsf4":
        return np.sqrt(1.0 + f_knee**4 / (ft2 * ft2))
    if shape == "nsf2":
        return np.sqrt(1.0 + f_knee**2 / ft2)
    if shape == "flicker":
        return ft2 ** -0.25          # sqrt(1 Hz / f̃)
    raise AssertionError(f"unhandled shape {shape!r}")  # registry is internal


def _resolve(name: str, level: Any, f_min: Any, f_knee: Any) -> tuple[NoiseSource, float, float, float | None]:
    src = _source(name)
    level = src.level if level is None else _check_level(level, name)
    return src, level, _check_f_min(f_min), _check_f_knee(src, f_knee)


def asd_native(name: str, f: Any, level: float | None = None, f_min: float = F_MIN,
               f_knee: float | None = None) -> np.ndarray:
    """One-sided ASD of source ``name`` in its native unit (``SOURCES[name].native_asd_unit``).

    ``level`` defaults to the paper's value, ``f_knee`` to the source's default knee.
    """
    src, level, f_min, f_knee = _resolve(name, level, f_min, f_knee)
    f = _check_frequencies(f)
    return level * _shape(src, f * f + f_min * f_min, f_knee)


def asd_model(name: str, f: Any, level: float | None = None, f_min: float = F_MIN,
              f_knee: float | None = None) -> np.ndarray:
    """One-sided ASD of the series returned by :func:`generate` (``SOURCES[name].asd_unit``).

    Equals ``scale · asd_native / (2π f̃)^integrations`` — e.g. for the laser
    ``WAVELENGTH · 30 Hz/Hz^1/2 · NSF(f̃) / (2π f̃)`` in m/Hz^1/2.
    """
    src, level, f_min, f_knee = _resolve(name, level, f_min, f_knee)
    f = _check_frequencies(f)
    ft2 = f * f + f_min * f_min
    out = (src.scale * level) * _shape(src, ft2, f_knee)
    if src.integrations:
        out = out / (4.0 * math.pi**2 * ft2) ** (src.integrations / 2.0)
    return out


# --------------------------------------------------------------------------- synthesis

def pad_length(n: int, fs: float, f_min: float = F_MIN) -> int:
    """FFT buffer length used to synthesise ``n`` samples (see module docstring)."""
    n, fs = _check_n_fs(n, fs)
    f_min = _check_f_min(f_min)
    decay = int(math.ceil(PAD_EFOLDS / (2.0 * math.pi * f_min) * fs))
    return scipy.fft.next_fast_len(n + max(n, decay), real=True)


def _transfer(src: NoiseSource, big_n: int, fs: float, level: float, f_min: float,
              f_knee: float | None, native: bool) -> np.ndarray:
    """Per-bin factor turning unit complex white coefficients (E|z|² = 2) into the rFFT of
    the series: sqrt(N·fs·S(f_k)/4) with S = (level·shape)² the one-sided native PSD, times
    ``scale · H(f)^integrations`` (leaky integrator H = 1/(2π(f_min + i f))) unless native."""
    m = big_n // 2 + 1
    f = np.arange(m) * (fs / big_n)
    ft2 = f * f + f_min * f_min
    amp = (level * math.sqrt(big_n * fs) / 2.0) * _shape(src, ft2, f_knee)
    if native:
        return amp
    if src.integrations == 0:
        return amp * src.scale
    h = 1.0 / (2.0 * math.pi * (f_min + 1j * f))
    return amp * (src.scale * h**src.integrations)


def _realise(transfer: np.ndarray, big_n: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """One Gaussian realisation: draw the coefficients, shape, inverse rFFT, keep n samples."""
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator (use stream_rng), got {type(rng).__name__}")
    m = big_n // 2 + 1
    z = rng.standard_normal(2 * m).view(np.complex128)
    z[0] = math.sqrt(2.0) * z[0].real            # DC is real, variance 2 like |z|^2
    if big_n % 2 == 0:
        z[-1] = math.sqrt(2.0) * z[-1].real      # so is Nyquist for even N
    z *= transfer
    return scipy.fft.irfft(z, big_n)[:n].copy()  # copy: do not keep the padded buffer alive


def _synthesise(src: NoiseSource, n: int, fs: float, level: float, rng: np.random.Generator,
                f_min: float, f_knee: float | None, native: bool,
                weight=None) -> np.ndarray:
    big_n = pad_length(n, fs, f_min)
    transfer = _transfer(src, big_n, fs, level, f_min, f_knee, native)
    f = np.arange(transfer.size) * (fs / big_n)
    if weight is not None:
        transfer = transfer * weight(f)
    return _realise(transfer, big_n, n, rng)


def generate(name: str, n: int, fs: float, level: float | None = None,
             rng: np.random.Generator | None = None, f_min: float = F_MIN,
             f_knee: float | None = None, weight=None) -> np.ndarray:
    """Seeded float64 series of ``n`` samples at ``fs`` whose one-sided ASD is :func:`asd_model`.

    ``weight`` (optional callable of frequency) multiplies the amplitude spectrum, e.g. to
    split a process into complementary low- and high-frequency parts.

    Units: ``SOURCES[name].unit`` (m for interferometric noises, s for clock/modulation timing).
    ``rng`` is required (use ``stream_rng(seed, name, label)``). A call consumes the same
    random numbers as :func:`generate_native` with the same arguments, so the two results of
    identically seeded generators are the same realisation (native and integrated).
    """
    src, level, f_min, f_knee = _resolve(name, level, f_min, f_knee)
    n, fs = _check_n_fs(n, fs)
    if rng is None:
        raise ValueError("generate needs an explicit rng (e.g. tqpipe.physics.noise.stream_rng(seed, name, label))")
    return _synthesise(src, n, fs, level, rng, f_min, f_knee, native=False, weight=weight)


def generate_native(name: str, n: int, fs: float, level: float | None = None,
                    rng: np.random.Generator | None = None, f_min: float = F_MIN,
                    f_knee: float | None = None) -> np.ndarray:
    """As :func:`generate`, in the native unit (ASD :func:`asd_native`): Hz for the laser,
    fractional frequency for clock and modulation, m/s² for the test mass."""
    src, level, f_min, f_knee = _resolve(name, level, f_min, f_knee)
    n, fs = _check_n_fs(n, fs)
    if rng is None:
        raise ValueError("generate_native needs an explicit rng (e.g. tqpipe.physics.noise.stream_rng(seed, name, label))")
    return _synthesise(src, n, fs, level, rng, f_min, f_knee, native=True)


def generate_shape(shape: str, n: int, fs: float, level: float, rng: np.random.Generator,
                   f_min: float = F_MIN, f_knee: float | None = None) -> np.ndarray:
    """``n`` samples at ``fs`` of a noise outside the registry (the closed loop's DWS sensing
    noise) with one-sided ASD ``level · shape(f̃)``, one of :data:`SHAPES` (``flicker``:
    ``level · sqrt(1 Hz/f̃)``), synthesised like every registered source (padded FFT, the
    same flattening at ``f_min``); not integrated: in the unit of ``level`` × Hz^1/2."""
    if shape not in SHAPES:
        raise ValueError(f"unknown noise shape {shape!r}; expected one of {SHAPES}")
    if (f_knee is None) != (shape == "flicker"):
        raise ValueError(f"noise shape {shape!r} {'takes no' if shape == 'flicker' else 'needs an'} f_knee")
    n, fs = _check_n_fs(n, fs)
    level = _finite_number(level, "level")
    f_min = _check_f_min(f_min)
    if rng is None:
        raise ValueError("generate_shape needs an explicit rng (tqpipe.rng.stream_rng)")
    big_n = pad_length(n, fs, f_min)
    f = np.arange(big_n // 2 + 1) * (fs / big_n)
    amp = (level * math.sqrt(big_n * fs) / 2.0) * _shape(shape, f * f + f_min * f_min, f_knee)
    return _realise(amp, big_n, n, rng)


# --------------------------------------------------------------------------- config / full set

def resolve_config(config: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Deep-merge ``config`` (the ``noise:`` section, possibly partial) onto
    :data:`DEFAULT_CONFIG` and validate it; errors name the key (``noise.laser.level``)."""
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in DEFAULT_CONFIG.items()}
    if config is None:
        config = {}
    if not isinstance(config, Mapping):
        raise ValueError(f"noise config must be a mapping, got {type(config).__name__}")
    for key, value in config.items():
        if key == "f_min":
            out["f_min"] = _check_f_min(value)
            continue
        if key not in SOURCES:
            raise ValueError(f"unknown key noise.{key}; expected f_min or one of {sorted(SOURCES)}")
        if not isinstance(value, Mapping):
            raise ValueError(f"noise.{key} must be a mapping, got {value!r}")
        for sub, v in value.items():
            if sub not in out[key]:
                raise ValueError(f"unknown key noise.{key}.{sub}; expected one of {sorted(out[key])}")
            out[key][sub] = v
    for name in SOURCES:
        entry = out[name]
        if not isinstance(entry["enabled"], bool):
            raise ValueError(f"noise.{name}.enabled must be true or false, got {entry['enabled']!r}")
        entry["level"] = _check_level(entry["level"], name)
        if "f_knee" in entry:
            entry["f_knee"] = _check_f_knee(SOURCES[name], entry["f_knee"])
    out["f_min"] = _check_f_min(out["f_min"])
    return out


def generate_all(n: int, fs: float, seed: int, config: Mapping[str, Any] | None = None,
                 sources: Iterable[str] | None = None,
                 workers: int = 1) -> dict[str, dict[str, np.ndarray]]:
    """Every enabled noise stream: ``{source: {label: series}}`` in :func:`generate` units.

    Stream ``(source, label)`` equals ``generate(source, n, fs, level, stream_rng(seed,
    source, label), f_min, f_knee)`` bit for bit — whichever other sources are enabled or
    requested, and whatever ``workers`` (threads; numpy's generators and pocketfft release
    the GIL). ``sources`` restricts the set (names are validated); disabled sources are
    omitted from the result.
    """
    cfg = resolve_config(config)
    n, fs = _check_n_fs(n, fs)
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    names = list(SOURCES) if sources is None else [_source(s).name for s in sources]
    f_min = cfg["f_min"]
    big_n = pad_length(n, fs, f_min)
    jobs = []
    for name in dict.fromkeys(names):
        entry = cfg[name]
        if not entry["enabled"]:
            continue
        src = SOURCES[name]
        transfer = _transfer(src, big_n, fs, entry["level"], f_min, entry.get("f_knee"), native=False)
        jobs.extend((name, label, transfer) for label in src.labels)

    def run(job):
        name, label, transfer = job
        return _realise(transfer, big_n, n, stream_rng(seed, name, label))

    if workers == 1:
        series = [run(job) for job in jobs]
    else:
        with ThreadPoolExecutor(max_workers=int(workers)) as pool:
            series = list(pool.map(run, jobs))
    out: dict[str, dict[str, np.ndarray]] = {}
    for (name, label, _), x in zip(jobs, series):
        out.setdefault(name, {})[label] = x
    return out
