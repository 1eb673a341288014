r"""Interferometric measurements of the six MOSAs (``docs/stages.md``, paper ``eq:carrier_meas``).

Signals are phases expressed as optical path length (m) with the LISA/pytdi sign (distant
minus local; the paper's is the overall negative, see ``docs/assumptions.md``). For MOSA
``ij`` (on spacecraft i, facing j; ``ik`` the other MOSA of i):

.. math::

   \mathrm{isi}_{ij} &= D_{ij}\,p_{ji} - p_{ij} + \mathrm{ttl}_{ij} + n^{\rm opt}_{ij,\rm isi}
       + n^{\rm ro}_{ij,\rm isi} - \lambda a_{ij} q_i, \\
   \mathrm{tmi}_{ij} &= p_{ik} - p_{ij} - 2\delta_{ij} + n^{\rm bl}_{ij} + n^{\rm opt}_{ij,\rm tmi}
       + n^{\rm ro}_{ij,\rm tmi} - \lambda c_{ij} q_i, \\
   \mathrm{rfi}_{ij} &= p_{ik} - p_{ij} + n^{\rm bl}_{ij} + n^{\rm opt}_{ij,\rm rfi}
       + n^{\rm ro}_{ij,\rm rfi} - \lambda b_{ij} q_i,

with :math:`p` the six lasers, :math:`\delta_{ij}` the test-mass displacement (it reaches
:math:`\xi_{ij}` as :math:`\delta_{ij} + D_{ij}\delta_{ji}`), :math:`n^{\rm bl}` the backlink
(identical in TMI and RFI, so it cancels in ξ), :math:`q_i` the clock timing deviation of
spacecraft i and :math:`a, b, c` the signed beatnote frequencies of the frequency plan
(sign rule of ``docs/clock.md``). TTL on the ISI (``eq:eta_k^TTL``, TMI part folded into ρ as in
``rho_def``):

.. math:: \mathrm{ttl}_{ij} = \rho^{\rm RX}_{ij} + D_{ij}\,\rho^{\rm TX}_{ji},\quad
          \rho^{N}_{m} = C^{N}_{m,\eta}(t)\,\eta_m + C^{N}_{m,\varphi}(t)\,\varphi_m,\quad
          C(t) = C_0 + C_1 (t - t_0)

from the *true* DWS angles, plus with ``ttl.quadratic`` the second-order terms
:math:`Q_{\eta\eta}\eta_m^2 + Q_{\varphi\varphi}\varphi_m^2 + Q_{\eta\varphi}\eta_m\varphi_m` in each ρ
(:mod:`tqpipe.physics.quadratic`). Sidebands (``docs/clock.md``, ν the GHz modulation frequencies,
:math:`M` the modulation timing jitter):

.. math::

   \mathrm{isi}^{\rm sb}_{ij} &= \mathrm{isi}_{ij}\big|_{\rm sb\ readout}
       + \lambda\left[\nu_{ji} D_{ij}(q_j + M_{ji}) - \nu_{ij}(q_i + M_{ij})
       - (\nu_{ji}(1-\dot d_{ij}) - \nu_{ij})\, q_i\right], \\
   \mathrm{rfi}^{\rm sb}_{ij} &= \mathrm{rfi}_{ij}\big|_{\rm sb\ readout}
       + \lambda\,(\nu_{ik} M_{ik} - \nu_{ij} M_{ij}),\qquad
   \mathrm{tmi}^{\rm sb}_{ij} = \mathrm{tmi}_{ij}\big|_{\rm sb\ readout}
       + \lambda\,(\nu_{ik} M_{ik} - \nu_{ij} M_{ij}).

Delayed terms use the *true* light travel times. Every measurement passes the phasemeter's
anti-aliasing stage (:mod:`tqpipe.physics.phasemeter`): the lasers, which carry eight orders of
magnitude more phase than the requirement, are simulated at the physics rate
``laser_oversample`` × fs with their full spectrum, read there at the delayed times (31st-order
Lagrange interpolation at that rate is exact to ~1e-16 below the stop band), filtered and
decimated; every other term is simulated band-limited at fs and filtered there by the
filter's polyphase branch, which is the same operation for such a series. The delayed small
terms (TX TTL, distant clock and modulation) use the TDI engine's interpolation at fs.
Samples whose delayed or filtered values would need data before the start or after the end
are cut (the product is a few tens of seconds shorter than the orbit grid), never padded.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

import numpy as np
import xarray as xr

from .. import labels
from . import noise, phasemeter, quadratic
from ..config import deep_merge, section_defaults
from ..constants import NU0, WAVELENGTH
from ..io import cf_attrs
from ..rng import stream_rng
from ..steplog import step
from ..tdi.delays import BandLimitedSeries, DelayModel
from ..tdi.evaluate import apply_polynomial

log = logging.getLogger(__name__)

DIRECTIONS = ("rx", "tx")
ANGLES = ("eta", "phi")
TERMS = ("constant", "drift")

#: seconds of laser simulated beyond the filter window at both ends (covers d + stencil)
LASER_MARGIN = 8.0


def merge(section: str, cfg: Mapping[str, Any] | None) -> dict:
    """``cfg`` (a possibly partial ``section`` of the config) deep-merged onto the schema's
    defaults of that section; an unknown key is an error that names it."""
    defaults = section_defaults(section)
    for key in cfg or {}:
        if key not in defaults:
            raise ValueError(f"unknown config key {key!r}; expected one of {sorted(defaults)}")
    return deep_merge(defaults, cfg or {})


def _nonnegative(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not np.isfinite(value) or value < 0:
        raise ValueError(f"{key} must be a finite number >= 0, got {value!r}")
    return float(value)


def _check_instrument(icfg: Mapping[str, Any]) -> None:
    """Validate the ``instrument:`` section (errors name the key)."""
    offsets = icfg["laser_offsets"]
    missing = [m for m in labels.MOSAS if m not in offsets]
    if missing:
        raise ValueError(f"instrument.laser_offsets lacks MOSAs {missing}")
    for side in ("left", "right"):
        nu = icfg["modulation_frequency"].get(side)
        if isinstance(nu, bool) or not isinstance(nu, (int, float, np.integer, np.floating)) or not nu > 0:
            raise ValueError(f"instrument.modulation_frequency.{side} must be > 0 Hz, got {nu!r}")
    order = icfg["delay_order"]
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 1 or order % 2 == 0:
        raise ValueError(f"instrument.delay_order must be an odd positive integer, got {order!r}")


def _require(ds: xr.Dataset, what: str, variables: Mapping[str, tuple[str, ...]]) -> None:
    """Input check: variables present with the expected dims and finite (names the problem)."""
    for name, dims in variables.items():
        if name not in ds:
            raise ValueError(f"{what}: required variable {name!r} is missing")
        if set(ds[name].dims) != set(dims):
            raise ValueError(f"{what}: variable {name!r} has dims {ds[name].dims}, expected {dims}")
        if "mosa" in dims or "link" in dims:
            dim = "mosa" if "mosa" in dims else "link"
            have = [str(v) for v in ds[name][dim].values]
            lack = [m for m in labels.MOSAS if m not in have]
            if lack:
                raise ValueError(f"{what}: variable {name!r} lacks {dim} {lack}")
        if not np.all(np.isfinite(ds[name].values)):
            raise ValueError(f"{what}: variable {name!r} contains NaN or inf")


def ttl_coefficients(cfg: Mapping[str, Any] | None, seed: int, duration: float) -> np.ndarray:
    """The 48 TTL parameters, shaped (mosa, direction, angle, term).

    Constants in m/rad, drifts in m/rad/s; every coefficient has its own random stream.
    """
    c = merge("ttl", cfg)
    if c["distribution"] != "uniform":
        raise ValueError(f"ttl.distribution: unknown value {c['distribution']!r}")
    if not isinstance(c["enabled"], bool):
        raise ValueError(f"ttl.enabled must be true or false, got {c['enabled']!r}")
    mag = _nonnegative(c["magnitude"], "ttl.magnitude")
    frac = _nonnegative(c["drift_fraction"], "ttl.drift_fraction")
    out = np.zeros((len(labels.MOSAS), 2, 2, 2))
    for m, mosa in enumerate(labels.MOSAS):
        for d, direction in enumerate(DIRECTIONS):
            for a, angle in enumerate(ANGLES):
                rng = stream_rng(seed, "ttl", mosa, direction, angle)
                c0 = rng.uniform(-mag, mag)
                out[m, d, a, 0] = c0
                out[m, d, a, 1] = c0 * frac * rng.uniform(-1.0, 1.0) / 86400.0
    return out


def drift_epoch(cfg: Mapping[str, Any] | None, t: np.ndarray) -> float:
    """t0 of the linear drift C(t) = C0 + C1 (t − t0)."""
    choice = merge("ttl", cfg)["drift_epoch"]
    if choice == "start":
        return float(t[0])
    if choice == "middle":
        return float(0.5 * (t[0] + t[-1]))
    raise ValueError(f"ttl.drift_epoch must be 'start' or 'middle', got {choice!r}")


def rho(coeffs: np.ndarray, direction: int, eta: np.ndarray, phi: np.ndarray, dt: np.ndarray) -> np.ndarray:
    """ρ^N for all six MOSAs: (mosa, time) m, from angles (mosa, time) rad and dt = t − t0."""
    c = coeffs[:, direction]  # (mosa, angle, term)
    return ((c[:, 0, 0, None] + c[:, 0, 1, None] * dt) * eta
            + (c[:, 1, 0, None] + c[:, 1, 1, None] * dt) * phi)


def beatnote_frequencies(offsets: Mapping[str, float], ltt_rate: np.ndarray) -> dict[str, np.ndarray]:
    """Signed beatnote frequencies (Hz) of ISI (a), RFI (b) and TMI (c = b), (mosa, time).

    a_ij = o_ji − o_ij − ν0 ḋ_ij (Doppler of the received beam), b_ij = o_ik − o_ij.
    """
    n = ltt_rate.shape[1]
    a = np.empty((6, n))
    b = np.empty((6, n))
    for k, ij in enumerate(labels.MOSAS):
        ji, ik = labels.reverse(ij), labels.adjacent_mosa(ij)
        a[k] = offsets[ji] - offsets[ij] - NU0 * ltt_rate[k]
        b[k] = offsets[ik] - offsets[ij]
    return {"isi": a, "rfi": b, "tmi": b.copy()}


def modulation_frequencies(cfg: Mapping[str, Any]) -> np.ndarray:
    nu = cfg["modulation_frequency"]
    return np.array([nu["left"] if labels.is_left(m) else nu["right"] for m in labels.MOSAS], dtype=float)


class Lasers:
    r"""The six lasers (phase, m), band-limited to fs/2 so they can be read at any time.

    Each laser has the full model spectrum. With ``common_below`` = :math:`f_c > 0` the six
    share one component :math:`c` below :math:`f_c` and are independent above it:
    :math:`p_{ij} = W_L * c + W_H * n_{ij}`, :math:`|W_L|^2 = 1/(1 + (f/f_c)^8)`,
    :math:`|W_H|^2 = 1 - |W_L|^2` (99.8 % independent at 2 f_c). Why: free-running lasers
    wander by ~100 m of phase over a day, a beatnote between two of them is that large, and
    its float64 rounding alone puts ~0.07 pm/Hz^1/2 into X (measured). The shared wander
    never needs to be stored: it cancels exactly in every local beat (RFI, TMI) and enters
    an ISI only as :math:`c(t-d) - c(t) = -\int_0^1 d\,\dot c(t - x d)\,dx`, evaluated by
    4-point Gauss–Legendre quadrature of the band-limited rate :math:`\dot c` (m/s, small),
    exact for a component that varies on 1e4 s scales across d ≈ 0.58 s.
    """

    GAUSS = np.polynomial.legendre.leggauss(4)

    def __init__(self, n: int, fs: float, seed: int, ncfg: Mapping[str, Any], oversample: int,
                 common_below: float = 0.0, margin: float = LASER_MARGIN):
        entry = ncfg["laser"]
        self.enabled = bool(entry["enabled"])
        self.n = n
        if not self.enabled:
            return
        if oversample < 2:
            raise ValueError(f"instrument.laser_oversample must be >= 2, got {oversample}")
        if common_below < 0:
            raise ValueError(f"instrument.laser_common_below must be >= 0, got {common_below}")
        pad = int(np.ceil(margin * fs)) * oversample
        n_sim = n * oversample + 2 * pad
        args = ("laser", n_sim, fs * oversample, entry["level"])
        # the full spectrum up to the physics rate's Nyquist: the anti-aliasing filter acts later
        kwargs = {"f_min": ncfg["f_min"], "f_knee": entry.get("f_knee")}
        fc = float(common_below)
        w_high = None
        self.common_rate = None
        if fc > 0:
            def w_high(f):
                r = (f / fc) ** 4
                return r / np.sqrt(1.0 + r * r)

            def w_rate(f):  # d/dt of the shared low-frequency part
                return 2j * np.pi * f / np.sqrt(1.0 + (f / fc) ** 8)

            rate = noise.generate(*args, rng=stream_rng(seed, "laser", "common"), weight=w_rate, **kwargs)
            self.common_rate = BandLimitedSeries(rate, fs, oversample, pad, n)
        self.own = {m: BandLimitedSeries(noise.generate(*args, rng=stream_rng(seed, "laser", m),
                                                        weight=w_high, **kwargs), fs, oversample, pad, n)
                    for m in labels.MOSAS}

    def local(self, mosa: str, start: int, count: int) -> np.ndarray:
        """Own (independent) part of laser ``mosa`` on ``count`` fine-grid samples from ``start``."""
        if not self.enabled:
            return np.zeros(count)
        return self.own[mosa].sample_fine(start, count)

    def received(self, mosa: str, start: int, count: int, delay: np.ndarray) -> np.ndarray:
        """D p_mosa − (shared part at the receiver) on the fine grid: what laser ``mosa`` adds
        to a distant ISI (``delay`` in s on the same samples)."""
        if not self.enabled:
            return np.zeros(count)
        out = self.own[mosa].sample_fine(start, count, delay)
        if self.common_rate is not None:
            nodes, weights = self.GAUSS
            for x, w in zip(0.5 * (nodes + 1.0), 0.5 * weights):
                out -= w * delay * self.common_rate.sample_fine(start, count, x * delay)
        return out


def _laser_terms(lasers: Lasers, ltt: np.ndarray, out: slice, aa: "phasemeter.PhasemeterFilter"
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Laser parts of the ISI (D p_ji − p_ij) and of the local beats (p_ik − p_ij), (mosa, m),
    simulated at the physics rate, anti-alias filtered and decimated onto the samples ``out``."""
    k, c = aa.oversample, aa.half_physics
    m = out.stop - out.start
    start, count = k * out.start - c, k * (m - 1) + 2 * c + 1
    pos = (start + np.arange(count)) / k  # fine samples in output-sample units
    grid = np.arange(ltt.shape[1])
    isi = np.empty((6, m))
    beat = np.empty((6, m))
    local = {mosa: lasers.local(mosa, start, count) for mosa in labels.MOSAS}
    for idx, ij in enumerate(labels.MOSAS):
        # d varies on orbital time scales: linear interpolation is exact to ~1e-15 s
        delay = np.interp(pos, grid, ltt[labels.LINKS.index(ij)])
        isi[idx] = aa.decimate(lasers.received(labels.reverse(ij), start, count, delay) - local[ij])
        beat[idx] = aa.decimate(local[labels.adjacent_mosa(ij)] - local[ij])
    return isi, beat


def _delayed(signals: np.ndarray, ltt: DelayModel, fs: float, order: int) -> tuple[np.ndarray, slice]:
    """D_ij applied to signals (mosa_index_of_source..., see caller): returns per link."""
    out = []
    valid = None
    for k, ij in enumerate(labels.LINKS):
        vals, sl = apply_polynomial({(f"D_{ij}",): 1.0}, signals[k], ltt, fs, order)
        out.append((vals, sl))
        valid = sl if valid is None else slice(max(valid.start, sl.start), min(valid.stop, sl.stop))
    res = np.stack([v[..., valid.start - sl.start: valid.stop - sl.start] for v, sl in out])
    return res, valid


def simulate_measurements(
    orbits: xr.Dataset,
    jitter: xr.Dataset,
    noise_cfg: Mapping[str, Any] | None,
    ttl_cfg: Mapping[str, Any] | None,
    instrument_cfg: Mapping[str, Any] | None,
    seed: int,
) -> xr.Dataset:
    """Measurement product (``results/measurements/{mode}_{modulation}.nc``)."""
    if "sampling_rate" not in orbits.attrs:
        raise ValueError("orbits: attribute 'sampling_rate' is missing")
    fs = float(orbits.attrs["sampling_rate"])
    _require(orbits, "orbits", {"ltt": ("link", "time"), "ltt_rate": ("link", "time")})
    _require(jitter, "jitter", {"dws_eta": ("mosa", "time"), "dws_phi": ("mosa", "time")})
    t = orbits["time"].values
    n = t.size
    if jitter.sizes.get("time") != n or not np.array_equal(jitter["time"].values, t):
        raise ValueError("jitter and orbit files are not on the same time grid "
                         f"({jitter.sizes.get('time')} vs {n} samples)")
    icfg = merge("instrument", instrument_cfg)
    _check_instrument(icfg)
    order = int(icfg["delay_order"])
    ltt = np.ascontiguousarray(orbits["ltt"].sel(link=list(labels.LINKS)).values)
    rate = orbits["ltt_rate"].sel(link=list(labels.LINKS)).values
    dm = DelayModel(ltt, fs)

    ncfg = noise.resolve_config(noise_cfg)
    # TTL parameters first: every config error is raised before any noise is synthesised
    tcfg = merge("ttl", ttl_cfg)
    coeffs = ttl_coefficients(tcfg, seed, float(n / fs))
    # second-order TTL (ttl.quadratic): its own streams, None when off (then nothing below changes)
    q_coeffs = quadratic.quadratic_coefficients(tcfg["quadratic"], seed)
    t0 = drift_epoch(tcfg, t)
    oversample = int(icfg["laser_oversample"])
    aa = phasemeter.design(fs, oversample, icfg["anti_aliasing"])
    with step(log, f"noise synthesis ({n} samples)"):
        streams = noise.generate_all(n, fs, seed, ncfg, sources=[s for s in noise.SOURCES if s != "laser"])
    with step(log, f"lasers at the physics rate ({oversample} x {fs:g} Hz)"):
        lasers = Lasers(n, fs, seed, ncfg, oversample, float(icfg["laser_common_below"]),
                    margin=LASER_MARGIN + aa.half_physics / (oversample * fs))

    def stream(source: str, label: str) -> np.ndarray:
        return streams[source][label] if source in streams else np.zeros(n)

    def extra_stream(source: str, tag: str, label: str) -> np.ndarray:
        entry = ncfg[source]
        if not entry["enabled"]:
            return np.zeros(n)
        return noise.generate(source, n, fs, entry["level"], stream_rng(seed, source, tag, label),
                              ncfg["f_min"], entry.get("f_knee"))

    # TTL from the true DWS angles
    eta = jitter["dws_eta"].sel(mosa=list(labels.MOSAS)).values
    phi = jitter["dws_phi"].sel(mosa=list(labels.MOSAS)).values
    rho_rx = rho(coeffs, 0, eta, phi, t - t0)
    rho_tx = rho(coeffs, 1, eta, phi, t - t0)
    if q_coeffs is not None:
        rho_rx = rho_rx + quadratic.rho_quadratic(q_coeffs, 0, eta, phi)
        rho_tx = rho_tx + quadratic.rho_quadratic(q_coeffs, 1, eta, phi)
    if not tcfg["enabled"]:
        rho_rx = np.zeros_like(rho_rx)
        rho_tx = np.zeros_like(rho_tx)

    mosa_index = {m: k for k, m in enumerate(labels.MOSAS)}
    sc_index = {s: k for k, s in enumerate(labels.SPACECRAFT)}
    nu = modulation_frequencies(icfg)
    freq = beatnote_frequencies(icfg["laser_offsets"], rate)
    q = np.stack([stream("clock", s) for s in labels.SPACECRAFT])
    mod = np.stack([stream("modulation", m) for m in labels.MOSAS])

    # what travels from the distant MOSA ji to MOSA ij: TX TTL, distant clock+modulation
    far = np.empty((6, 3, n))
    for k, ij in enumerate(labels.LINKS):
        ji = mosa_index[labels.reverse(ij)]
        j = sc_index[labels.emitter(ij)]
        far[k, 1] = rho_tx[ji]
        far[k, 2] = nu[ji] * (q[j] + mod[ji])
    delayed, valid = _delayed(far[:, 1:], dm, fs, order)
    delayed = np.concatenate([np.zeros((6, 1, delayed.shape[-1])), delayed], axis=1)
    sl = valid
    # the filter consumes half its length at both ends of the fs-rate terms
    final = slice(valid.start + aa.half_length, valid.stop - aa.half_length)
    if final.stop - final.start < 2:
        raise ValueError(f"duration {n / fs:g} s is too short for the anti-aliasing filter "
                         f"({2 * aa.half_length / fs:g} s) and the delays")
    with step(log, "laser beatnotes: delays, anti-aliasing filter, decimation"):
        laser_isi, laser_beat = _laser_terms(lasers, ltt, final, aa)

    def cut(x: np.ndarray) -> np.ndarray:
        return x[..., sl]

    out = {name: np.empty((6, sl.stop - sl.start)) for name in
           ("isi_carrier", "tmi_carrier", "rfi_carrier", "isi_sideband", "tmi_sideband", "rfi_sideband", "ttl_true")}
    for k, ij in enumerate(labels.MOSAS):
        i = sc_index[labels.receiver(ij)]
        ik = mosa_index[labels.adjacent_mosa(ij)]
        ttl = cut(rho_rx[k]) + delayed[k, 1]
        lam_q = WAVELENGTH * cut(q[i])
        # laser parts are added after the filter (physics-rate path), see _laser_terms
        common_isi = ttl + cut(stream("optical", ij))
        tm = -2.0 * cut(stream("testmass", ij))
        bl = cut(stream("backlink", ij))
        opt_tmi = cut(extra_stream("optical", "tmi", ij))
        opt_rfi = cut(extra_stream("optical", "rfi", ij))
        out["ttl_true"][k] = ttl
        out["isi_carrier"][k] = common_isi + cut(stream("readout_isi_carrier", ij)) - cut(freq["isi"][k]) * lam_q
        out["tmi_carrier"][k] = (tm + bl + opt_tmi + cut(stream("readout_tmi_carrier", ij))
                                 - cut(freq["tmi"][k]) * lam_q)
        out["rfi_carrier"][k] = (bl + opt_rfi + cut(stream("readout_rfi_carrier", ij))
                                 - cut(freq["rfi"][k]) * lam_q)
        sb_isi_clock = WAVELENGTH * (delayed[k, 2] - nu[k] * (cut(q[i]) + cut(mod[k]))
                                     - (nu[mosa_index[labels.reverse(ij)]] * (1 - cut(rate[k])) - nu[k]) * cut(q[i]))
        out["isi_sideband"][k] = (common_isi + cut(stream("readout_isi_sideband", ij))
                                  - cut(freq["isi"][k]) * lam_q + sb_isi_clock)
        sb_local = WAVELENGTH * (nu[ik] * cut(mod[ik]) - nu[k] * cut(mod[k]))
        out["tmi_sideband"][k] = (tm + bl + opt_tmi + cut(stream("readout_tmi_sideband", ij))
                                  - cut(freq["tmi"][k]) * lam_q + sb_local)
        out["rfi_sideband"][k] = (bl + opt_rfi + cut(stream("readout_rfi_sideband", ij))
                                  - cut(freq["rfi"][k]) * lam_q + sb_local)

    laser_part = {"isi_carrier": laser_isi, "isi_sideband": laser_isi, "tmi_carrier": laser_beat,
                  "tmi_sideband": laser_beat, "rfi_carrier": laser_beat, "rfi_sideband": laser_beat}
    for name in out:
        out[name] = aa.apply(out[name]) + laser_part.get(name, 0.0)
    sl = final
    tt = t[sl]
    coords = {
        "time": ("time", tt, cf_attrs("s", "time since start (geocentric coordinate time)")),
        "mosa": ("mosa", list(labels.MOSAS), cf_attrs("1", "MOSA label ij: on spacecraft i pointing to j")),
        "direction": ("direction", list(DIRECTIONS), cf_attrs("1", "TTL beam: received (rx) or transmitted (tx)")),
        "angle": ("angle", list(ANGLES), cf_attrs("1", "DWS angle: pitch (eta) or yaw (phi)")),
        "term": ("term", list(TERMS), cf_attrs("1", "TTL coefficient term: C(t) = constant + drift (t - t0)")),
    }
    long = {
        "isi_carrier": "inter-spacecraft interferometer, carrier (optical path length)",
        "tmi_carrier": "test-mass interferometer, carrier (optical path length)",
        "rfi_carrier": "reference interferometer, carrier (optical path length)",
        "isi_sideband": "inter-spacecraft interferometer, sideband (optical path length)",
        "tmi_sideband": "test-mass interferometer, sideband (optical path length)",
        "rfi_sideband": "reference interferometer, sideband (optical path length)",
        "ttl_true": "true TTL contribution to the ISI carrier (rho_RX + D rho_TX)",
    }
    data = {name: (("mosa", "time"), arr, cf_attrs("m", long[name])) for name, arr in out.items()}
    data["ttl_coefficients"] = (("mosa", "direction", "angle", "term"), coeffs,
                                cf_attrs("m rad-1 (constant); m rad-1 s-1 (drift)",
                                         "true TTL coupling coefficients", drift_epoch=t0))
    data["isi_beatnote_frequency"] = (("mosa", "time"), freq["isi"][:, sl], cf_attrs("Hz", "signed ISI beatnote frequency a_ij"))
    data["rfi_beatnote_frequency"] = (("mosa", "time"), freq["rfi"][:, sl], cf_attrs("Hz", "signed RFI beatnote frequency b_ij"))
    data["tmi_beatnote_frequency"] = (("mosa", "time"), freq["tmi"][:, sl], cf_attrs("Hz", "signed TMI beatnote frequency c_ij"))
    data["modulation_frequency"] = (("mosa",), nu, cf_attrs("Hz", "sideband modulation frequency nu_ij"))
    data["phasemeter_filter_taps"] = (("tap",), aa.taps_physics,
                                      cf_attrs("1", "anti-aliasing FIR at the physics rate (zero phase, centre-stamped)"))
    attrs = {"sampling_rate": fs, "delay_order": order, "laser_oversample": oversample, "cut_start": int(sl.start),
             "cut_stop": int(n - sl.stop), "ttl_drift_epoch": t0, "ttl_magnitude": float(tcfg["magnitude"]),
             "sign_convention": "LISA/pytdi: isi_ij = D_ij p_ji - p_ij (distant minus local), metres",
             **aa.attrs(float(icfg["anti_aliasing"]["pass_band"]), float(icfg["anti_aliasing"]["stop_band"]))}
    if q_coeffs is not None:
        coords["quadratic_term"] = ("quadratic_term", list(quadratic.QUADRATIC_TERMS),
                                    cf_attrs("1", "second-order TTL term: eta^2, phi^2, eta*phi of the true angles"))
        data["ttl_quadratic_coefficients"] = (("mosa", "direction", "quadratic_term"), q_coeffs,
                                              cf_attrs("m rad-2", "true second-order TTL coupling coefficients"))
        attrs["ttl_quadratic_magnitude"] = float(tcfg["quadratic"]["magnitude"])
    return xr.Dataset(data, coords=coords, attrs=attrs)
