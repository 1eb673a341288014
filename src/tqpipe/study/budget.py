r"""Noise budget of the TDI channels: each noise source alone through the full pipeline,
beside its analytic constant-delay transfer.

Analytic transfers (constant delays)
------------------------------------
A combination is :math:`X = \sum_m P_m y_m` with :math:`P_m = \sum_n c_{mn}\Pi_{mn}`.  With
constant delays every chain is a pure time shift, :math:`\Pi \to e^{-2\pi i f\tau(\Pi)}`,
:math:`\tau = \sum_{D_{xy}\in\Pi} d_{xy} - \sum_{A_{xy}\in\Pi} d_{yx}` (an advancement
:math:`A_{xy}` is the inverse of :math:`D_{yx}`, hence the negative shift), so

.. math:: \hat P_m(f) = \sum_n c_{mn}\, e^{-2\pi i f \tau(\Pi_{mn})}.

Nothing is written by hand: the polynomials are the catalogue's, and for noise entering the
*raw* measurements (isi/tmi/rfi carriers) they are the η-level polynomials composed with the
ξ/η definitions (:func:`tqpipe.tdi.on_carriers`, the very composition :func:`run_tdi`
evaluates).  A noise *stream* :math:`s` (one realisation, ASD :math:`S_s^{1/2}`) enters
measurement :math:`m` as :math:`\sum_k w_{smk}\,\Pi_{smk}\,s` (the couplings of its source in
:data:`tqpipe.physics.sources.SOURCES`, which the instrument adds; e.g. laser ``ji`` reaches
``isi_ij`` as :math:`+D_{ij}p_{ji}`),
and the channel's one-sided ASD is

.. math:: S_X(f) = \sum_s \Big|\sum_m \hat P_m(f)\sum_k w_{smk}
          e^{-2\pi i f\tau_{\rm true}(\Pi_{smk})}\Big|^2 S_s(f).

Streams are mutually independent (the instrument draws one generator per stream), and
correlations *within* a stream (one readout in two η through ξ's :math:`D(\cdot)` terms, one
laser in several measurements, one clock in six) are kept exactly because the sum over
:math:`m` is coherent.  TDI may use other delays than the instrument (ranging bias): the
:math:`\hat P_m` use the TDI delays and the stream weights the true ones — with constant
delays this gives the laser residual left by the bias exactly, and zero without it.
Beatnote frequencies (clock noise) vary slowly with the Doppler; :math:`|H|^2` is averaged
over snapshots of them.

What the analytic model does not hold: time-varying delays (second-generation laser floor,
the null channels' arm-drift residual), the clock correction (corrected clock, modulation,
sideband readout) and TTL (its angles are not stationary noise of known spectrum) — those
cases carry NaN in ``analytic_asd``.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from .. import labels
from ..physics import noise
from . import requirement
from ..config import section_defaults
from ..constants import WAVELENGTH
from ..spectra import tdi_asd
from ..physics.instrument import beatnote_frequencies, merge
from ..tdi import TdiSettings, load_catalogue, on_carriers, run_tdi
from ..tdi.combination import Combination
from ..tdi.response import chain_delay, combination_response, constant_delays

logger = logging.getLogger(__name__)

@dataclass(frozen=True)
class Case:
    """One case of the budget: which noise sources run (every other one and TTL off), how TDI
    reads them and whether the analytic model covers them."""

    name: str
    sources: tuple[str, ...]      # noise sources on; () with ``ttl``: TTL alone
    ttl: bool = False
    bias: bool | None = None      # TDI with the orbit's ranging bias; None: as tdi.use_ranging_bias
    variable: str = "tdi"         # run_tdi output read ("tdi_uncorrected": before the clock correction)
    analytic: str | None = None   # delays of the analytic model's combination: "tdi", "bias"; None: none


#: presentation order of the per-source cases (by ``NoiseSource.case``); a source whose case
#: is not listed follows these, in registry order
_ORDER = ("laser", "clock", "modulation", "readout", "readout_sideband", "optical", "testmass", "backlink")


def _source_cases() -> list[Case]:
    """The per-source cases from the registry: one per ``NoiseSource.case``; the laser with
    true delays and with the ranging bias, the clock before and after its correction."""
    groups: dict[str, tuple[str, ...]] = {}
    for name, src in noise.SOURCES.items():
        groups[src.case] = groups.get(src.case, ()) + (name,)
    cases = []
    for group in sorted(groups, key=lambda g: _ORDER.index(g) if g in _ORDER else len(_ORDER)):
        sources = groups[group]
        if group == "laser":
            # with true delays the constant-delay laser residual is zero: no model
            cases += [Case("laser", sources, bias=False), Case("laser_bias", sources, bias=True, analytic="bias")]
        elif group == "clock":
            cases += [Case("clock_uncorrected", sources, variable="tdi_uncorrected", analytic="tdi"),
                      Case("clock_corrected", sources)]
        else:
            carrier = any(m.endswith("_carrier") for s in sources for c in noise.SOURCES[s].couplings for m in c.into)
            cases.append(Case(group, sources, analytic="tdi" if carrier else None))
    return cases


#: per-source cases of the budget (plotting order), then TTL alone
SOURCE_CASES: tuple[Case, ...] = tuple(_source_cases()) + (Case("ttl", (), ttl=True),)
#: the names of the cases, then the total (the configured instrument)
CASES: tuple[str, ...] = tuple(c.name for c in SOURCE_CASES) + ("total",)
READOUT_SOURCES: tuple[str, ...] = tuple(s for s, src in noise.SOURCES.items() if src.case == "readout")

Stream = tuple[np.ndarray, dict[str, list[tuple[float, tuple[str, ...]]]]]


# --------------------------------------------------------------------------- transfers

def stream_asd(combination: Combination, streams: Sequence[Stream], f: np.ndarray,
               tdi_delays: Any, true_delays: Any | None = None) -> np.ndarray:
    r"""One-sided ASD of ``combination`` driven by independent ``streams`` (module docstring).

    Each stream is ``(asd, {measurement: [(weight, chain), ...]})`` with ``asd`` on ``f``.
    ``tdi_delays`` are used for the combination's polynomials, ``true_delays`` (default: the
    same) for the chains by which a stream enters a measurement.
    """
    f = np.asarray(f, dtype=float)
    p = combination_response(combination, f, tdi_delays)
    dt = constant_delays(tdi_delays if true_delays is None else true_delays)
    psd = np.zeros(f.shape)
    for asd, entries in streams:
        h = np.zeros(f.shape, dtype=complex)
        for meas, terms in entries.items():
            if meas not in p:
                continue
            w = sum(c * np.exp(-2j * np.pi * f * chain_delay(ch, dt)) for c, ch in terms)
            h += p[meas] * w
        psd += np.abs(h) ** 2 * np.asarray(asd) ** 2
    return np.sqrt(psd)


def carrier_streams(source: str, f: np.ndarray, noise_cfg: Mapping[str, Any] | None = None,
                    beatnotes: Mapping[str, np.ndarray] | None = None) -> list[Stream]:
    """The independent streams of ``source`` and how each enters the carrier measurements.

    Read from the source's couplings in :data:`tqpipe.physics.noise.SOURCES`, the description
    the instrument adds (tqpipe sign, metres): one stream per instance label and tag, each
    ``{"isi_ij": [(weight, chain), ...], ...}``. ``beatnotes`` (for couplings of timing
    noise, the clock): ``{"isi": a, "rfi": b, "tmi": c}``, each (6,) Hz in ``labels.MOSAS``
    order. Sideband-only sources (modulation, sideband readout) have no carrier streams.
    """
    ncfg = noise.resolve_config(noise_cfg)
    entry = ncfg[source]
    src = noise.SOURCES[source]
    asd = noise.asd_model(source, f, entry["level"], ncfg["f_min"], entry.get("f_knee"))
    if beatnotes is None and any(c.beatnote for c in src.couplings):
        raise ValueError(f"{source} streams need the beatnote frequencies")
    tags = dict.fromkeys(c.tag for c in src.couplings)
    out: list[Stream] = []
    for label in src.labels:
        for tag in tags:
            entries: dict[str, list[tuple[float, tuple[str, ...]]]] = {}
            for c in (c for c in src.couplings if c.tag == tag):
                for k, mosa in enumerate(labels.MOSAS):
                    stream, chain = noise.instance_of(c.instance, mosa)
                    if stream != label:
                        continue
                    for meas in (m for m in c.into if m.endswith("_carrier")):
                        ifo = meas.split("_")[0]
                        weight = c.weight * WAVELENGTH * float(beatnotes[ifo][k]) if c.beatnote else c.weight
                        entries.setdefault(f"{ifo}_{mosa}", []).append((weight, chain))
            if entries:
                out.append((asd, entries))
    return out


def analytic_source_asd(combination: Combination, sources: Sequence[str], f: np.ndarray,
                        tdi_delays: Any, true_delays: Any | None = None,
                        noise_cfg: Mapping[str, Any] | None = None,
                        beatnotes: Mapping[str, np.ndarray] | None = None, snapshots: int = 8) -> np.ndarray:
    """Constant-delay ASD of η-level ``combination`` (composed with ξ/η here) from ``sources``.

    ``beatnotes`` (for timing noise, the clock) may be (6, n) time series: |H|² is averaged over
    ``snapshots`` evenly spaced samples of them.
    """
    comb = on_carriers(combination)
    psd = np.zeros(np.shape(f))
    for src in sources:
        if any(c.beatnote for c in noise.SOURCES[src].couplings):  # timing noise: the Doppler moves its weights
            series = {k: np.atleast_2d(np.asarray(v, dtype=float).T).T for k, v in beatnotes.items()}
            n = next(iter(series.values())).shape[1]
            idx = np.unique(np.linspace(0, n - 1, max(1, min(snapshots, n))).round().astype(int))
            acc = np.zeros(np.shape(f))
            for i in idx:
                snap = {k: v[:, i] for k, v in series.items()}
                acc += stream_asd(comb, carrier_streams(src, f, noise_cfg, snap), f, tdi_delays, true_delays) ** 2
            psd += acc / idx.size
        else:
            psd += stream_asd(comb, carrier_streams(src, f, noise_cfg), f, tdi_delays, true_delays) ** 2
    return np.sqrt(psd)


# --------------------------------------------------------------------------- simulations

def _crop(ds: xr.Dataset, n: int) -> xr.Dataset:
    return ds.isel(time=slice(0, n))


def _only(ncfg: Mapping[str, Any], sources: Sequence[str]) -> dict[str, Any]:
    out = {"f_min": ncfg["f_min"]}
    for name in noise.SOURCES:
        out[name] = {**ncfg[name], "enabled": name in sources and bool(ncfg[name]["enabled"])}
    return out


def noise_budget(orbits: xr.Dataset, jitter: xr.Dataset, sections: Mapping[str, Any] | None, seed: int,
                 duration: float | None = None, channels: Sequence[str] = ("X", "C3_12_r1"),
                 fmax: float = 1.0, fmin: float | None = None) -> xr.Dataset:
    """Per-source noise budget: one measurement + TDI run per case of :data:`CASES`.

    Parameters
    ----------
    orbits, jitter
        Orbit and jitter products on the same time grid; only their first
        ``duration`` seconds are used.
    sections
        The config sections ``noise``, ``ttl``, ``instrument``, ``tdi`` and
        ``requirement`` by name (each may be missing or
        partial: the schema's defaults fill the rest; ``tdi`` keys used:
        ``order``, ``delay_order``, ``clock_correction``, ``reduce_modulation``,
        ``use_ranging_bias``, ``catalogue_extra``).  Per-source cases keep the configured
        levels and switch every other source (and TTL) off; a source disabled in the config
        gives an all-NaN case.  ``laser`` uses the true delays, ``laser_bias`` adds the orbit
        ``ranging_bias``; every other case follows ``tdi.use_ranging_bias``.
        ``clock_corrected`` has the modulation noise off; ``modulation`` is modulation alone.
        ``total`` is the configured instrument.
    seed
        Root seed (same streams as the measurement stage with this seed).
    duration
        Simulated span (s), default the schema's ``figures.noise_budget.duration``; the
        spectra (:func:`tqpipe.spectra.tdi_asd`) start at ``fmin = max(1e-4, 8/duration)``
        unless given, or at the lowest bin the estimator resolves without leakage if that
        is higher.
    channels
        Catalogue channels (default X and the null channel C3_12_r1).

    Returns
    -------
    Dataset with ``asd`` (case, channel, frequency) m/Hz^1/2 (the clock-corrected channel,
    except ``clock_uncorrected``), ``analytic_asd`` (same dims; NaN without an analytic
    model), ``requirement_asd`` (channel, frequency).
    """
    setup = _Setup.read(orbits, jitter, sections, duration)
    fmin = max(1e-4, 8.0 / float(setup.duration)) if fmin is None else fmin
    results = _simulate_cases(setup, seed, channels)
    freqs, asd = _spectra(results, channels, setup.fs, fmin, fmax)
    true_d = constant_delays(setup.ltt.values)
    bias_d = {l: true_d[l] + b for l, b in zip(labels.LINKS, setup.bias)}
    tdi_d = bias_d if setup.tdi["use_ranging_bias"] else true_d
    out_asd = np.full((len(CASES), len(channels), freqs.size), np.nan)
    for (case, ch), a in asd.items():
        out_asd[CASES.index(case), list(channels).index(ch)] = a
    out_an = _analytic(setup, results, channels, freqs, {"tdi": tdi_d, "bias": bias_d}, true_d)
    req = np.stack([requirement.per_link_asd(setup.catalogue[ch], freqs, tdi_d, setup.requirement,
                                             f_min=setup.noise["f_min"]) for ch in channels])
    coords = {
        "case": ("case", list(CASES), {"units": "1", "long_name": "noise case (source alone, or total)"}),
        "channel": ("channel", list(channels), {"units": "1", "long_name": "TDI channel"}),
        "frequency": ("frequency", freqs, {"units": "Hz", "long_name": "centre of the log frequency bin"}),
    }
    data = {
        "asd": (("case", "channel", "frequency"), out_asd,
                {"units": "m/Hz^1/2", "long_name": "simulated ASD of the channel (tqpipe.spectra.tdi_asd)"}),
        "analytic_asd": (("case", "channel", "frequency"), out_an,
                         {"units": "m/Hz^1/2", "long_name": "analytic constant-delay ASD (NaN: no model)"}),
        "requirement_asd": (("channel", "frequency"), req,
                            {"units": "m/Hz^1/2",
                             "long_name": "requirement level x NSF single-link noise in every eta through the channel"}),
    }
    attrs = {"duration": float(setup.duration), "sampling_rate": setup.fs, "seed": int(seed), "fmin": float(fmin),
             "fmax": float(fmax), "use_ranging_bias": int(bool(setup.tdi["use_ranging_bias"])),
             "disabled_cases": ",".join(c for c, r in results.items() if r is None),
             "mean_ltt": float(np.mean(list(true_d.values())))}
    return xr.Dataset(data, coords=coords, attrs=attrs)


@dataclass(frozen=True)
class _Setup:
    """The budget's inputs: the cropped products and the config sections, defaults filled."""

    orbits: xr.Dataset
    jitter: xr.Dataset
    fs: float
    duration: float
    noise: dict[str, Any]
    ttl: dict[str, Any]
    instrument: Mapping[str, Any] | None   # as given (simulate_measurements fills it)
    tdi: dict[str, Any]
    requirement: dict[str, Any]
    catalogue: dict[str, Combination]
    ltt: xr.DataArray                      # true delays (link, time), s
    bias: np.ndarray                       # ranging bias per link, s

    @classmethod
    def read(cls, orbits: xr.Dataset, jitter: xr.Dataset, sections: Mapping[str, Any] | None,
             duration: float | None) -> "_Setup":
        sections = dict(sections or {})
        unknown = set(sections) - {"noise", "ttl", "instrument", "tdi", "requirement"}
        if unknown:
            raise ValueError(f"noise budget: unknown config sections {sorted(unknown)}; "
                             "expected noise, ttl, instrument, tdi, requirement")
        if duration is None:
            duration = section_defaults("figures")["noise_budget"]["duration"]
        fs = float(orbits.attrs["sampling_rate"])
        n = int(round(float(duration) * fs))
        if n < 64 or n > orbits.sizes["time"]:
            raise ValueError(f"budget duration {duration} s needs between 64 and {orbits.sizes['time']} samples at fs={fs}")
        orb = _crop(orbits, n)
        tdi = {**section_defaults("tdi"), **dict(sections.get("tdi") or {})}
        extra = tdi["catalogue_extra"]
        return cls(
            orbits=orb, jitter=_crop(jitter, n), fs=fs, duration=duration,
            noise=noise.resolve_config(sections.get("noise")), ttl=dict(sections.get("ttl") or {}),
            instrument=sections.get("instrument"), tdi=tdi,
            requirement={**section_defaults("requirement"), **dict(sections.get("requirement") or {})},
            catalogue=load_catalogue(extra=list(extra)) if extra else load_catalogue(),
            ltt=orb["ltt"].sel(link=list(labels.LINKS)),
            bias=orb["ranging_bias"].sel(link=list(labels.LINKS)).values,
        )


def _simulate_cases(setup: _Setup, seed: int, channels: Sequence[str]) -> dict[str, xr.DataArray | None]:
    """The TDI output of every case (None: its sources are disabled); cases with the same
    sources, TTL and delays share one measurement + TDI run, and every run the noise streams
    and lasers the runs before it drew."""
    from ..physics.instrument import simulate_measurements

    settings = TdiSettings.from_config(setup.tdi)
    ncfg = setup.noise
    kept: dict = {}  # each noise stream and the lasers drawn once for every case

    def run(ncase: Mapping[str, Any], ttl_on: bool, use_bias: bool) -> xr.Dataset:
        meas = simulate_measurements(setup.orbits, setup.jitter, ncase, {**setup.ttl, "enabled": ttl_on},
                                     setup.instrument, seed, kept)
        ltt = setup.ltt.sel(time=meas["time"]).values + (setup.bias[:, None] if use_bias else 0.0)
        return run_tdi(meas, ltt, setup.fs, list(channels), settings, catalogue=setup.catalogue)

    ttl_enabled = bool(setup.ttl.get("enabled", True))
    results: dict[str, xr.DataArray | None] = {}
    done: dict[tuple, xr.Dataset] = {}
    for case in SOURCE_CASES:
        sources = tuple(s for s in case.sources if ncfg[s]["enabled"])
        ttl_on = case.ttl and ttl_enabled
        use_bias = bool(setup.tdi["use_ranging_bias"]) if case.bias is None else case.bias
        if not sources and not ttl_on:
            results[case.name] = None
            continue
        key = (sources, ttl_on, use_bias)
        if key not in done:
            done[key] = run(_only(ncfg, sources), ttl_on, use_bias)
        results[case.name] = done[key][case.variable]
    total = run(ncfg, ttl_enabled, setup.tdi["use_ranging_bias"])
    results["total"] = total["tdi"]
    return results


def _spectra(results: Mapping[str, xr.DataArray | None], channels: Sequence[str], fs: float, fmin: float,
             fmax: float) -> tuple[np.ndarray, dict[tuple[str, str], np.ndarray]]:
    """Frequencies and the ASD of every simulated (case, channel), on their common time span."""
    present = [r for r in results.values() if r is not None]
    if not present:
        raise ValueError("noise budget: every noise source and TTL is disabled")
    t0 = max(float(r["time"].values[0]) for r in present)
    t1 = min(float(r["time"].values[-1]) for r in present)
    freqs = None
    asd = {}
    for case, r in results.items():
        if r is None:
            continue
        r = r.sel(time=slice(t0, t1))
        for ch in channels:
            fc, a = tdi_asd(r.sel(channel=ch).values, fs, fmin=fmin, fmax=fmax)
            if freqs is None:
                freqs = fc
            elif fc.shape != freqs.shape or not np.allclose(fc, freqs):
                raise AssertionError("budget cases gave different frequency bins")  # same length by construction
            asd[case, ch] = a
    return freqs, asd


def _analytic(setup: _Setup, results: Mapping[str, xr.DataArray | None], channels: Sequence[str],
              freqs: np.ndarray, delays: Mapping[str, Any], true_d: Any) -> np.ndarray:
    """Analytic constant-delay ASD (case, channel, frequency) of the simulated cases that have
    a model (NaN elsewhere); delays are time averages over the simulated span."""
    icfg = merge("instrument", setup.instrument)
    beat = beatnote_frequencies(icfg["laser_offsets"], setup.orbits["ltt_rate"].sel(link=list(labels.LINKS)).values)
    out = np.full((len(CASES), len(channels), freqs.size), np.nan)
    for c, ch in enumerate(channels):
        for k, case in enumerate(SOURCE_CASES):
            if case.analytic is not None and results.get(case.name) is not None:
                srcs = tuple(s for s in case.sources if setup.noise[s]["enabled"])
                out[k, c] = analytic_source_asd(setup.catalogue[ch], srcs, freqs, delays[case.analytic], true_d,
                                                setup.noise, beat)
    return out
