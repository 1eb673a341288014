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

The noise terms are not written here: each source's couplings in
:data:`tqpipe.physics.sources.SOURCES` say which of its streams enter which measurement with
what weight, and :func:`simulate_measurements` adds exactly those (in the registry's order),
after TTL and before the sidebands' timing term (:func:`_sideband_timing`).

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
from .lasers import LASER_MARGIN, Lasers, laser_terms
from .sources import add_term
from ..config import deep_merge, section_defaults
from ..constants import NU0, WAVELENGTH
from ..io import cf_attrs
from ..rng import stream_rng
from ..steplog import step
from ..tdi.delays import DelayModel
from ..tdi.evaluate import apply_polynomial

log = logging.getLogger(__name__)

DIRECTIONS = ("rx", "tx")
ANGLES = ("eta", "phi")
TERMS = ("constant", "drift")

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


def _delayed(signals: np.ndarray, ltt: DelayModel, fs: float, order: int) -> tuple[np.ndarray, slice]:
    """D_ij applied to ``signals`` (link, ...): per link, on the range valid for all links."""
    out = []
    valid = None
    for k, ij in enumerate(labels.LINKS):
        vals, sl = apply_polynomial({(f"D_{ij}",): 1.0}, signals[k], ltt, fs, order)
        out.append((vals, sl))
        valid = sl if valid is None else slice(max(valid.start, sl.start), min(valid.stop, sl.stop))
    res = np.stack([v[..., valid.start - sl.start: valid.stop - sl.start] for v, sl in out])
    return res, valid


def _drawn(kept: dict, key: tuple, make) -> Any:
    """``make()`` once per ``key`` in ``kept``, its arrays made read-only: a stream shared by
    several runs must reach each of them unchanged."""
    if key not in kept:
        value = make()
        for x in value.values() if isinstance(value, dict) else (value,):
            if isinstance(x, np.ndarray):
                x.flags.writeable = False
        kept[key] = value
    return kept[key]


def _spectrum_key(ncfg: Mapping[str, Any], source: str) -> tuple:
    """What a stream of ``source`` depends on in the noise config besides its name."""
    entry = ncfg[source]
    return (source, entry["level"], entry.get("f_knee"), ncfg["f_min"])


class _Streams:
    """The fs-rate noise streams of one run (the lasers have their own path): each drawn once,
    zeros when its source is disabled. ``kept`` (a dict): streams drawn by an earlier run of the
    same job are taken from it and new ones are left in it. A stream depends only on its seed,
    name, length, rate and spectrum (:func:`tqpipe.physics.noise.generate_all`), never on which
    other sources are on, so runs that switch sources on and off (the noise budget's cases)
    each get the bits a run of their own draws."""

    def __init__(self, n: int, fs: float, seed: int, ncfg: Mapping[str, Any], dm: DelayModel, order: int,
                 kept: dict | None = None):
        self.n, self.fs, self.seed, self.ncfg = n, fs, seed, ncfg
        self.dm, self.order = dm, order
        self.kept = {} if kept is None else kept
        with step(log, f"noise synthesis ({n} samples)"):
            self.base = self._base([s for s in noise.SOURCES if s != "laser" and ncfg[s]["enabled"]])

    def _base(self, sources: list[str]) -> dict[str, dict[str, np.ndarray]]:
        keys = {s: ("streams", self.n, self.fs, self.seed, *_spectrum_key(self.ncfg, s)) for s in sources}
        missing = [s for s in sources if keys[s] not in self.kept]
        drawn = noise.generate_all(self.n, self.fs, self.seed, self.ncfg, sources=missing) if missing else {}
        return {s: _drawn(self.kept, keys[s], lambda s=s: drawn[s]) for s in sources}

    def full(self, source: str, label: str, tag: str = "") -> np.ndarray:
        """Stream ``(source, [tag,] label)`` on the whole grid."""
        if not tag:
            return self.base[source][label] if source in self.base else np.zeros(self.n)
        entry = self.ncfg[source]
        if not entry["enabled"]:
            return np.zeros(self.n)
        key = ("tagged", self.n, self.fs, self.seed, *_spectrum_key(self.ncfg, source), tag, label)
        return _drawn(self.kept, key, lambda: noise.generate(
            source, self.n, self.fs, entry["level"], stream_rng(self.seed, source, tag, label),
            self.ncfg["f_min"], entry.get("f_knee")))

    def read(self, source: str, label: str, tag: str, chain: tuple[str, ...], sl: slice) -> np.ndarray:
        """The stream on the samples ``sl``, through the delay ``chain`` if any."""
        x = self.full(source, label, tag)
        if not chain:
            return x[sl]
        vals, have = apply_polynomial({chain: 1.0}, x, self.dm, self.fs, self.order)
        return vals[sl.start - have.start: sl.stop - have.start]


def _noise_sum(acc: np.ndarray | None, name: str, k: int, streams: _Streams,
               beatnotes: Mapping[str, np.ndarray], sl: slice) -> np.ndarray:
    """``acc`` plus the fs-rate noise of measurement ``name`` of MOSA ``labels.MOSAS[k]``: every
    coupling of the registry into it (lasers excepted), in the registry's order."""
    mosa = labels.MOSAS[k]
    for src in noise.SOURCES.values():
        if src.name == "laser":
            continue
        for cp in src.couplings:
            if name not in cp.into:
                continue
            label, chain = noise.instance_of(cp.instance, mosa)
            x = streams.read(src.name, label, cp.tag, chain, sl)
            if cp.beatnote:  # a timing deviation: the beatnote turns it into phase
                x = beatnotes[name.split("_")[0]][k][sl] * (WAVELENGTH * x)
            acc = add_term(acc, cp.weight, x)
    return acc


def _sideband_timing(streams: _Streams, nu: np.ndarray, rate: np.ndarray, distant: np.ndarray, sl: slice
                    ) -> dict[str, np.ndarray]:
    r"""The clock and modulation timing on the sidebands (``docs/clock.md``), (mosa, m), on the
    valid range: :math:`\lambda[\nu_{ji} D_{ij}(q_j + M_{ji}) - \nu_{ij}(q_i + M_{ij})
    - (\nu_{ji}(1-\dot d_{ij}) - \nu_{ij}) q_i]` on the ISI and :math:`\lambda(\nu_{ik} M_{ik}
    - \nu_{ij} M_{ij})` on TMI and RFI. ``distant`` is :math:`D_{ij}\,\nu_{ji}(q_j + M_{ji})`."""
    isi = np.empty((6, sl.stop - sl.start))
    local = np.empty_like(isi)
    for k, ij in enumerate(labels.MOSAS):
        q_i = streams.full("clock", labels.receiver(ij))[sl]
        mod, mod_ik = streams.full("modulation", ij)[sl], streams.full("modulation", labels.adjacent_mosa(ij))[sl]
        ji, ik = labels.MOSAS.index(labels.reverse(ij)), labels.MOSAS.index(labels.adjacent_mosa(ij))
        isi[k] = WAVELENGTH * (distant[k] - nu[k] * (q_i + mod) - (nu[ji] * (1 - rate[k][sl]) - nu[k]) * q_i)
        local[k] = WAVELENGTH * (nu[ik] * mod_ik - nu[k] * mod)
    return {"isi_sideband": isi, "tmi_sideband": local, "rfi_sideband": local}


def _check_inputs(orbits: xr.Dataset, jitter: xr.Dataset) -> tuple[float, np.ndarray]:
    """The sampling rate and time grid of the orbit and jitter products (checked to agree)."""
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
    return fs, t


def _ttl_rho(jitter: xr.Dataset, tcfg: Mapping[str, Any], coeffs: np.ndarray, q_coeffs: np.ndarray | None,
             dt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """ρ_RX and ρ_TX (mosa, time) from the true DWS angles (zeros with TTL off)."""
    eta = jitter["dws_eta"].sel(mosa=list(labels.MOSAS)).values
    phi = jitter["dws_phi"].sel(mosa=list(labels.MOSAS)).values
    rho_rx = rho(coeffs, 0, eta, phi, dt)
    rho_tx = rho(coeffs, 1, eta, phi, dt)
    if q_coeffs is not None:
        rho_rx = rho_rx + quadratic.rho_quadratic(q_coeffs, 0, eta, phi)
        rho_tx = rho_tx + quadratic.rho_quadratic(q_coeffs, 1, eta, phi)
    if not tcfg["enabled"]:
        rho_rx = np.zeros_like(rho_rx)
        rho_tx = np.zeros_like(rho_tx)
    return rho_rx, rho_tx


def _distant_terms(rho_tx: np.ndarray, q: np.ndarray, mod: np.ndarray, nu: np.ndarray, dm: DelayModel,
                   fs: float, order: int) -> tuple[np.ndarray, np.ndarray, slice]:
    """What travels from the distant MOSA ji to MOSA ij, delayed by D_ij: the TX TTL and
    ν_ji (q_j + M_ji); both (link, m) on the valid range, which is returned too."""
    n = rho_tx.shape[1]
    far = np.empty((6, 2, n))
    for k, ij in enumerate(labels.LINKS):
        ji = labels.MOSAS.index(labels.reverse(ij))
        j = labels.SPACECRAFT.index(labels.emitter(ij))
        far[k, 0] = rho_tx[ji]
        far[k, 1] = nu[ji] * (q[j] + mod[ji])
    delayed, valid = _delayed(far, dm, fs, order)
    return delayed[:, 0], delayed[:, 1], valid


#: variables of the measurement product, (mosa, time) m
_LONG_NAMES = {
    "isi_carrier": "inter-spacecraft interferometer, carrier (optical path length)",
    "tmi_carrier": "test-mass interferometer, carrier (optical path length)",
    "rfi_carrier": "reference interferometer, carrier (optical path length)",
    "isi_sideband": "inter-spacecraft interferometer, sideband (optical path length)",
    "tmi_sideband": "test-mass interferometer, sideband (optical path length)",
    "rfi_sideband": "reference interferometer, sideband (optical path length)",
    "ttl_true": "true TTL contribution to the ISI carrier (rho_RX + D rho_TX)",
}


def _assemble(ttl: np.ndarray, streams: _Streams, beatnotes: Mapping[str, np.ndarray],
              timing: Mapping[str, np.ndarray], sl: slice) -> dict[str, np.ndarray]:
    """The fs-rate part of every measurement on the valid range, before the filter: TTL
    (ISI only), the registry's noise couplings, then the sidebands' timing term."""
    m = ttl.shape[1]
    out = {name: np.empty((6, m)) for name in _LONG_NAMES}
    for k in range(6):
        out["ttl_true"][k] = ttl[k]
        for name in noise.MEASUREMENTS:
            acc = _noise_sum(ttl[k] if name.startswith("isi") else None, name, k, streams, beatnotes, sl)
            if acc is None:  # no source couples into it
                acc = np.zeros(m)
            out[name][k] = acc + timing[name][k] if name in timing else acc
    return out


def simulate_measurements(
    orbits: xr.Dataset,
    jitter: xr.Dataset,
    noise_cfg: Mapping[str, Any] | None,
    ttl_cfg: Mapping[str, Any] | None,
    instrument_cfg: Mapping[str, Any] | None,
    seed: int,
    kept: dict | None = None,
) -> xr.Dataset:
    """Measurement product (``results/measurements/{mode}_{modulation}.nc``).

    ``kept``: a dict shared by several calls of one job with the same orbits, seed, length and
    rate. The noise streams and lasers one call draws are left in it and the next call takes
    them instead of drawing them again (the same bits; the noise budget's cases)."""
    fs, t = _check_inputs(orbits, jitter)
    n = t.size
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
    rho_rx, rho_tx = _ttl_rho(jitter, tcfg, coeffs, q_coeffs, t - t0)
    nu = modulation_frequencies(icfg)
    freq = beatnote_frequencies(icfg["laser_offsets"], rate)
    streams = _Streams(n, fs, seed, ncfg, dm, order, kept)
    with step(log, f"lasers at the physics rate ({oversample} x {fs:g} Hz)"):
        common_below, margin = float(icfg["laser_common_below"]), LASER_MARGIN + aa.half_physics / (oversample * fs)
        key = ("lasers", n, fs, seed, ncfg["laser"]["enabled"], *_spectrum_key(ncfg, "laser"), oversample,
               common_below, margin)
        lasers = _drawn(streams.kept, key, lambda: Lasers(n, fs, seed, ncfg, oversample, common_below, margin=margin))
    q = np.stack([streams.full("clock", s) for s in labels.SPACECRAFT])
    mod = np.stack([streams.full("modulation", m) for m in labels.MOSAS])
    ttl_tx, timing_far, valid = _distant_terms(rho_tx, q, mod, nu, dm, fs, order)
    # the filter consumes half its length at both ends of the fs-rate terms
    final = slice(valid.start + aa.half_length, valid.stop - aa.half_length)
    if final.stop - final.start < 2:
        raise ValueError(f"duration {n / fs:g} s is too short for the anti-aliasing filter "
                         f"({2 * aa.half_length / fs:g} s) and the delays")
    with step(log, "laser beatnotes: delays, anti-aliasing filter, decimation"):
        laser_part = laser_terms(lasers, ltt, final, aa)

    ttl = rho_rx[:, valid] + ttl_tx
    out = _assemble(ttl, streams, freq, _sideband_timing(streams, nu, rate, timing_far, valid), valid)
    # laser parts are added after the filter (physics-rate path), see laser_terms
    for name in out:
        out[name] = aa.apply(out[name]) + laser_part.get(name, 0.0)
    return _dataset(out, t, final, n, coeffs, q_coeffs, t0, freq, nu, aa, fs, order, oversample, tcfg, icfg)


def _dataset(out: Mapping[str, np.ndarray], t: np.ndarray, sl: slice, n: int, coeffs: np.ndarray,
             q_coeffs: np.ndarray | None, t0: float, freq: Mapping[str, np.ndarray], nu: np.ndarray,
             aa: "phasemeter.PhasemeterFilter", fs: float, order: int, oversample: int,
             tcfg: Mapping[str, Any], icfg: Mapping[str, Any]) -> xr.Dataset:
    """The measurement product: the measurements on the output samples ``sl`` with the TTL
    coefficients, frequency plan and filter that made them."""
    tt = t[sl]
    coords = {
        "time": ("time", tt, cf_attrs("s", "time since start (geocentric coordinate time)")),
        "mosa": ("mosa", list(labels.MOSAS), cf_attrs("1", "MOSA label ij: on spacecraft i pointing to j")),
        "direction": ("direction", list(DIRECTIONS), cf_attrs("1", "TTL beam: received (rx) or transmitted (tx)")),
        "angle": ("angle", list(ANGLES), cf_attrs("1", "DWS angle: pitch (eta) or yaw (phi)")),
        "term": ("term", list(TERMS), cf_attrs("1", "TTL coefficient term: C(t) = constant + drift (t - t0)")),
    }
    data = {name: (("mosa", "time"), arr, cf_attrs("m", _LONG_NAMES[name])) for name, arr in out.items()}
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
