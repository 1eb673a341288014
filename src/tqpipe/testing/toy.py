r"""Small exact simulators that validate the TDI engine in tests and benchmarks (never shipped results).

They are *not* the instrument model; they exist so that the TDI code can be tested against
inputs whose delayed values are known far more accurately than the TDI interpolation:

* :func:`toy_delays` — realistic time-varying, unequal delays (d_ij ≠ d_ji);
* :func:`coloured_noise` — Gaussian noise with a given one-sided ASD, synthesised at an
  oversampled rate and band-limited to the Nyquist frequency of the output rate, so that it
  can be evaluated at arbitrary (delayed) times with negligible error
  (:class:`BandLimitedSeries`);
* :func:`laser_measurements` — carrier ISI/TMI/RFI with six independent lasers only;
* :func:`clock_measurements` — the clock/sideband toy of the clock-noise correction (carrier and
  sideband ISI, RFI, TMI with USO and modulation noise), in metres.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping

import numpy as np

from .. import labels
from ..constants import WAVELENGTH
from ..tdi.delays import BandLimitedSeries
from ..tdi.search.residuals import BREATHING_PERIOD, reference_delays

logger = logging.getLogger(__name__)

#: TianQin Kepler period used for the breathing of the toy delays (s)
TOY_PERIOD = BREATHING_PERIOD


def nsf(f: np.ndarray, knee: float = 4e-3) -> np.ndarray:
    """Noise shape function sqrt(1 + (4 mHz/f)^4)."""
    f = np.asarray(f, dtype=float)
    return np.sqrt(1.0 + (knee / f) ** 4)


def laser_asd_metres(f: np.ndarray, level_hz: float = 30.0, f_min: float = 1e-5) -> np.ndarray:
    r"""Laser phase ASD in metres: :math:`\lambda\,30/(2\pi f)\,\mathrm{NSF}(f)`, flat below ``f_min``."""
    ff = np.maximum(np.asarray(f, dtype=float), f_min)
    return WAVELENGTH * level_hz / (2 * np.pi * ff) * nsf(ff)


def toy_delays(n: int, fs: float, *, drift_scale: float = 1.0, seed: int = 1,
               t0: float = 0.0) -> np.ndarray:
    """Realistic time-varying, unequal TianQin delays (6, n): the search's reference delays
    (:func:`tqpipe.tdi.search.residuals.reference_delays`), so tests and the residual meter
    share one delay model."""
    return reference_delays(n, fs, drift_scale=drift_scale, seed=seed, t0=t0)


class SplitSeries:
    """Noise = low-frequency sinusoids (evaluated in extended precision) + band-limited rest.

    A float64 series of a 100 m laser phase is not band-limited at the 1e-14 m level (its
    quantisation is white up to the storage rate), which would put an artificial ~0.1 pm
    floor into a laser-cancellation test.  The large low-frequency part (f <= ``split``) is
    therefore kept as exact sinusoids evaluated in ``numpy.longdouble``; :meth:`sample`
    returns longdouble so that measurement differences are formed before rounding.
    """

    def __init__(self, freqs: np.ndarray, amps: np.ndarray, phases: np.ndarray, fs: float, n_out: int,
                 high: BandLimitedSeries | None):
        L = np.longdouble
        self.freqs = np.asarray(freqs, dtype=L)
        self.amps = np.asarray(amps, dtype=L)
        self.phases = np.asarray(phases, dtype=L)
        self.fs = float(fs)
        self.n_out = int(n_out)
        self.high = high

    def _base(self) -> np.ndarray:
        """sum_k a_k sin(w_k t_n + phi_k) in longdouble (cached), by blocked rotation.

        Exact sines at block starts, then sin(x + jw/fs) = sin x cos(jw/fs) + cos x
        sin(jw/fs) inside each block: a few longdouble multiply-adds per sample instead
        of a longdouble sine.
        """
        if getattr(self, "_sum", None) is None:
            L = np.longdouble
            blk = 1024
            nb = -(-self.n_out // blk)
            two_pi = L(2) * L(np.pi)
            j = np.arange(blk, dtype=L) / L(self.fs)
            tb = np.arange(nb, dtype=L) * L(blk) / L(self.fs)
            total = np.zeros((nb, blk), dtype=L)
            for f, a, ph in zip(self.freqs, self.amps, self.phases):
                xb = two_pi * f * tb + ph
                xj = two_pi * f * j
                total += a * (np.sin(xb)[:, None] * np.cos(xj)[None, :] + np.cos(xb)[:, None] * np.sin(xj)[None, :])
            self._sum = total.reshape(-1)[: self.n_out]
        return self._sum

    def sample(self, shift: np.ndarray | float = 0.0) -> np.ndarray:
        """Values (longdouble) at t_n - shift_n.

        sin(w(t - s) + phi) = sin(wt + phi) - [sin(wt + phi)(1 - cos ws) + cos(wt + phi) sin ws];
        the bracket is small (|ws| < 0.01 rad) and is computed in float64 (relative error
        1e-16 of < 1 m).
        """
        L = np.longdouble
        base = self._base()
        sh = np.broadcast_to(np.asarray(shift, dtype=float), (self.n_out,))
        if np.any(sh != 0):
            t = np.arange(self.n_out) / self.fs
            corr = np.zeros(self.n_out)
            for f, a, ph in zip(self.freqs.astype(float), self.amps.astype(float), self.phases.astype(float)):
                arg = 2 * np.pi * f * t + ph
                x = 2 * np.pi * f * sh
                corr += a * (np.sin(arg) * (2 * np.sin(x / 2) ** 2) + np.cos(arg) * np.sin(x))
            out = base - corr.astype(L)
        else:
            out = base.copy()
        if self.high is not None:
            out += self.high.sample(shift).astype(L)
        return out


def coloured_noise(asd: Callable[[np.ndarray], np.ndarray], duration: float, fs: float,
                   rng: np.random.Generator, *, oversample: int = 8, margin: float = 20.0,
                   split: float | None = None) -> BandLimitedSeries | SplitSeries:
    r"""Gaussian noise with one-sided ASD ``asd(f)``, band-limited to ``fs/2``.

    Synthesised in the frequency domain at ``fs*oversample`` over the output span plus
    ``margin`` seconds on each side, with zero content above ``fs/2``; evaluation at any
    time in the span by 32-point Lagrange interpolation at the oversampled rate is then
    accurate to ~1e-20 relative (the signal occupies 1/8 of that rate's band).  With
    ``split`` (Hz) the Fourier components at f <= split become exact sinusoids
    (:class:`SplitSeries`).
    """
    fs_sim = fs * oversample
    n_out = int(round(duration * fs))
    pad = int(np.ceil(margin * fs)) * oversample
    n = n_out * oversample + 2 * pad
    n += n % 2
    f = np.fft.rfftfreq(n, 1 / fs_sim)
    amp = np.zeros_like(f)
    band = (f > 0) & (f <= fs / 2)
    amp[band] = asd(f[band]) * np.sqrt(n * fs_sim / 4.0)
    spec = amp * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
    if split is None:
        return BandLimitedSeries(np.fft.irfft(spec, n), fs, oversample, pad, n_out)
    low = (f > 0) & (f <= split)
    # irfft: x_m = (1/n) [X_0 + 2 sum_k Re(X_k e^{2 pi i k m/n})] -> amplitude 2|X_k|/n
    t_shift = pad / fs_sim  # the output grid starts at sim index `pad`
    freqs = f[low]
    amps = 2 * np.abs(spec[low]) / n
    phases = np.angle(spec[low]) + 2 * np.pi * freqs * t_shift
    spec_hi = spec.copy()
    spec_hi[low] = 0.0
    high = BandLimitedSeries(np.fft.irfft(spec_hi, n), fs, oversample, pad, n_out)
    return SplitSeries(freqs, amps, np.mod(phases, 2 * np.pi), fs, n_out, high)


def laser_measurements(ltt: np.ndarray, fs: float, rng: np.random.Generator, *,
                       asd: Callable[[np.ndarray], np.ndarray] = laser_asd_metres,
                       split: float | None = 1e-3) -> tuple[dict[str, np.ndarray], dict[str, BandLimitedSeries]]:
    r"""Carrier ISI/TMI/RFI (m) with six independent lasers only, tqpipe sign.

    ``isi_ij = p_ji(t - d_ij(t)) - p_ij(t)``, ``rfi_ij = tmi_ij = p_ik - p_ij``; ``ltt`` are
    the *true* delays (6, n).  Components below ``split`` Hz are exact sinusoids in
    extended precision (:class:`SplitSeries`; None for a plain float64 series, e.g. for
    speed benchmarks).  Returns (measurements, lasers).
    """
    n = ltt.shape[1]
    lasers = {m: coloured_noise(asd, n / fs, fs, rng, split=split) for m in labels.MOSAS}
    local = {m: lasers[m].sample() for m in labels.MOSAS}
    meas: dict[str, np.ndarray] = {}
    for k, ij in enumerate(labels.LINKS):
        ji = labels.reverse(ij)
        ik = labels.adjacent_mosa(ij)
        # differences formed before rounding to float64 (see SplitSeries)
        meas[f"isi_{ij}"] = np.asarray(lasers[ji].sample(ltt[k]) - local[ij], dtype=float)
        meas[f"rfi_{ij}"] = np.asarray(local[ik] - local[ij], dtype=float)
        meas[f"tmi_{ij}"] = meas[f"rfi_{ij}"].copy()
    return meas, lasers


def default_frequency_plan(n: int, fs: float, ltt: np.ndarray, *, drift: bool = True
                           ) -> dict[str, np.ndarray]:
    r"""The instrument's default beatnote-frequency plan (Hz, signed recorded rates, as the clock-noise correction expects):
    :func:`tqpipe.physics.instrument.beatnote_frequencies` with the default laser offsets, Doppler
    from the finite-difference rate of ``ltt`` when ``drift`` (else constant beatnotes)."""
    from ..config import section_defaults
    from ..physics.instrument import beatnote_frequencies

    rate = np.gradient(ltt, 1 / fs, axis=1) if drift else np.zeros((len(labels.LINKS), n))
    return beatnote_frequencies(section_defaults("instrument")["laser_offsets"], rate)


#: modulation frequencies (Hz): 2.4 GHz left, 2.401 GHz right (the clock-noise correction example)
DEFAULT_MODULATION = {m: (2.4e9 if labels.is_left(m) else 2.401e9) for m in labels.MOSAS}
#: the toy clock and modulation spectra are flat below this frequency (Hz)
CLOCK_F_MIN = 1e-5


def clock_measurements(ltt: np.ndarray, fs: float, rng: np.random.Generator, *,
                       freq: Mapping[str, np.ndarray] | None = None,
                       modulation: Mapping[str, float] | None = None,
                       uso_asd: Callable[[np.ndarray], np.ndarray] | None = None,
                       modulation_asd: Callable[[np.ndarray], np.ndarray] | None = None,
                       with_lasers: bool = False
                       ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], dict[str, float]]:
    r"""Clock/sideband toy of the clock-noise correction, converted to metres (× WAVELENGTH).

    Clock timing deviations :math:`q_i` (s) from the USO fractional-frequency ASD
    (default :math:`7\times10^{-14}\sqrt{1\,\mathrm{Hz}/f}`, timing ASD = that/(2πf)),
    modulation timing jitter :math:`M_{ij}` (s) from :math:`2.7\times10^{-14}\,\mathrm{NSF}(f)`
    /(2πf), both flat below :data:`CLOCK_F_MIN`.  In cycles:

    * ``isi_ij = −a_ij q_i`` (+ lasers if ``with_lasers``),
    * ``isi_sb_ij = ν_ji q_j(t−d_ij) + ν_ji M_ji(t−d_ij) − ν_ij (q_i + M_ij) − a_sb,ij q_i``
      (+ the carrier laser terms), :math:`a_{sb} = a + \nu_{ji}(1-\dot d_{ij}) - \nu_{ij}`,
    * ``rfi_ij = −b_ij q_i``, ``rfi_sb_ij = rfi_ij + ν_ik M_ik − ν_ij M_ij``,
    * ``tmi_ij = −c_ij q_i``.

    Returns (measurements in metres, frequencies dict {isi, rfi, tmi} (6, n) Hz,
    modulation frequencies Hz).
    """
    n = ltt.shape[1]
    freq = dict(default_frequency_plan(n, fs, ltt)) if freq is None else dict(freq)
    nu = dict(DEFAULT_MODULATION if modulation is None else modulation)

    def _uso(f):
        ff = np.maximum(f, CLOCK_F_MIN)
        return 7e-14 * np.sqrt(1.0 / ff) / (2 * np.pi * ff)

    def _mod(f):
        ff = np.maximum(f, CLOCK_F_MIN)
        return 2.7e-14 * nsf(ff) / (2 * np.pi * ff)

    uso = uso_asd or _uso
    mod = modulation_asd or _mod
    q = {s: coloured_noise(uso, n / fs, fs, rng) for s in labels.SPACECRAFT}
    M = {m: coloured_noise(mod, n / fs, fs, rng) for m in labels.MOSAS}
    qt = {s: q[s].sample() for s in labels.SPACECRAFT}
    Mt = {m: M[m].sample() for m in labels.MOSAS}
    if with_lasers:
        laser_meas, _ = laser_measurements(ltt, fs, rng)
    meas: dict[str, np.ndarray] = {}
    for k, ij in enumerate(labels.LINKS):
        i, j = ij[0], ij[1]
        ji = labels.reverse(ij)
        ik = labels.adjacent_mosa(ij)
        a, b, c = freq["isi"][k], freq["rfi"][k], freq["tmi"][k]
        ddot = np.gradient(ltt[k], 1 / fs)
        a_sb = a + nu[ji] * (1 - ddot) - nu[ij]
        isi = -a * qt[i]
        isi_sb = (nu[ji] * (q[j].sample(ltt[k]) + M[ji].sample(ltt[k])) - nu[ij] * (qt[i] + Mt[ij]) - a_sb * qt[i])
        rfi = -b * qt[i]
        rfi_sb = rfi + nu[ik] * Mt[ik] - nu[ij] * Mt[ij]
        tmi = -c * qt[i]
        lam = WAVELENGTH
        meas[f"isi_{ij}"] = lam * isi
        meas[f"isi_sb_{ij}"] = lam * isi_sb
        meas[f"rfi_{ij}"] = lam * rfi
        meas[f"rfi_sb_{ij}"] = lam * rfi_sb
        meas[f"tmi_{ij}"] = lam * tmi
        if with_lasers:
            for kind in ("isi", "rfi", "tmi"):
                meas[f"{kind}_{ij}"] = meas[f"{kind}_{ij}"] + laser_meas[f"{kind}_{ij}"]
            meas[f"isi_sb_{ij}"] = meas[f"isi_sb_{ij}"] + laser_meas[f"isi_{ij}"]
            meas[f"rfi_sb_{ij}"] = meas[f"rfi_sb_{ij}"] + laser_meas[f"rfi_{ij}"]
    return meas, freq, nu


def residual_asd(x: np.ndarray, fs: float, *, fmin: float = 1e-4, fmax: float = 1.0,
                 lowpass: float | None = 1.2, bins_per_decade: int = 8,
                 crop: int = 3000, split: float = 2e-3) -> tuple[np.ndarray, np.ndarray]:
    r"""Leakage-safe one-sided ASD of a TDI residual on log bins in [fmin, fmax].

    TDI residuals carry interpolation error growing ~f^32 toward Nyquist, up to 1e6 times
    the in-band level, which a plain Welch estimate leaks into the band.  So: zero-phase
    20th-order Butterworth low-pass at ``lowpass`` Hz (edges cropped) and a Hann Welch
    with 2^14-sample segments for f >= ``split``; for f < ``split`` a second low-pass at
    10·split and a long segment (n/4).
    """
    from scipy import signal

    y = np.asarray(x, dtype=float)
    if lowpass is not None and lowpass < fs / 2:
        y = signal.sosfiltfilt(signal.butter(20, lowpass, fs=fs, output="sos"), y)[crop:-crop]
    yl = signal.sosfiltfilt(signal.butter(12, 10 * split, fs=fs, output="sos"), y)[crop:-crop]
    long = max(256, yl.size // 4)
    f1, p1 = signal.welch(yl, fs, nperseg=long, window="hann", detrend="linear")
    f2, p2 = signal.welch(y, fs, nperseg=min(2 ** 14, y.size), window="hann", detrend="linear")
    edges = np.logspace(np.log10(fmin), np.log10(fmax), int(round(np.log10(fmax / fmin) * bins_per_decade)) + 1)
    fc, out = [], []
    for lo, hi in zip(edges[:-1], edges[1:]):
        f, p = (f1, p1) if hi <= split else (f2, p2)
        sel = (f >= lo) & (f <= hi) & (f > 0)
        if not sel.any():
            continue
        fc.append(np.sqrt(lo * hi))
        out.append(np.sqrt(p[sel].mean()))
    return np.asarray(fc), np.asarray(out)
