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
measurement :math:`m` as :math:`\sum_k w_{smk}\,\Pi_{smk}\,s` (the instrument model in
:mod:`tqpipe.physics.instrument`, e.g. laser ``ji`` reaches ``isi_ij`` as :math:`+D_{ij}p_{ji}`),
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

#: per-source cases of the budget, in plotting order, then the total
CASES: tuple[str, ...] = ("laser", "laser_bias", "clock_uncorrected", "clock_corrected", "modulation",
                          "readout", "readout_sideband", "optical", "testmass", "backlink", "ttl", "total")
READOUT_SOURCES: tuple[str, ...] = tuple(s for s in noise.SOURCES if s.startswith("readout_") and s.endswith("_carrier"))
SIDEBAND_READOUT_SOURCES: tuple[str, ...] = tuple(s for s in noise.SOURCES if s.startswith("readout_") and s.endswith("_sideband"))
#: noise sources enabled in each per-source case (TTL handled separately)
CASE_SOURCES: dict[str, tuple[str, ...]] = {
    "laser": ("laser",), "laser_bias": ("laser",),
    "clock_uncorrected": ("clock",), "clock_corrected": ("clock",),
    "modulation": ("modulation",), "readout": READOUT_SOURCES, "readout_sideband": SIDEBAND_READOUT_SOURCES, "optical": ("optical",),
    "testmass": ("testmass",), "backlink": ("backlink",), "ttl": (),
}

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

    Mirrors :func:`tqpipe.physics.instrument.simulate_measurements` (tqpipe sign, metres):
    ``isi_ij ⊃ D_ij p_ji − p_ij + n_isi − λ a_ij q_i``, ``tmi_ij ⊃ p_ik − p_ij − 2δ_ij + n_bl +
    n_tmi − λ c_ij q_i``, ``rfi_ij ⊃ p_ik − p_ij + n_bl + n_rfi − λ b_ij q_i``.  ``beatnotes``
    (clock only): ``{"isi": a, "rfi": b, "tmi": c}``, each (6,) Hz in ``labels.MOSAS`` order.
    Sideband-only sources (modulation, sideband readout) have no carrier streams.
    """
    ncfg = noise.resolve_config(noise_cfg)
    entry = ncfg[source]
    asd = noise.asd_model(source, f, entry["level"], ncfg["f_min"], entry.get("f_knee"))
    out: list[Stream] = []
    if source == "laser":
        for m in labels.MOSAS:
            adj = labels.adjacent_mosa(m)
            rev = labels.reverse(m)
            out.append((asd, {f"isi_{m}": [(-1.0, ())], f"isi_{rev}": [(1.0, (f"D_{rev}",))],
                              f"rfi_{m}": [(-1.0, ())], f"tmi_{m}": [(-1.0, ())],
                              f"rfi_{adj}": [(1.0, ())], f"tmi_{adj}": [(1.0, ())]}))
    elif source.startswith("readout_"):
        _, ifo, beam = source.split("_")
        if beam == "carrier":
            out += [(asd, {f"{ifo}_{m}": [(1.0, ())]}) for m in labels.MOSAS]
    elif source == "optical":
        out += [(asd, {f"{ifo}_{m}": [(1.0, ())]}) for m in labels.MOSAS for ifo in ("isi", "tmi", "rfi")]
    elif source == "testmass":
        out += [(asd, {f"tmi_{m}": [(-2.0, ())]}) for m in labels.MOSAS]
    elif source == "backlink":
        out += [(asd, {f"tmi_{m}": [(1.0, ())], f"rfi_{m}": [(1.0, ())]}) for m in labels.MOSAS]
    elif source == "clock":
        if beatnotes is None:
            raise ValueError("clock streams need the beatnote frequencies")
        for s in labels.SPACECRAFT:
            entries = {}
            for m in labels.mosas_of(s):
                k = labels.MOSAS.index(m)
                for ifo in ("isi", "tmi", "rfi"):
                    entries[f"{ifo}_{m}"] = [(-WAVELENGTH * float(beatnotes[ifo][k]), ())]
            out.append((asd, entries))
    elif source != "modulation":
        raise ValueError(f"no carrier model for noise source {source!r}")
    return out


def analytic_source_asd(combination: Combination, sources: Sequence[str], f: np.ndarray,
                        tdi_delays: Any, true_delays: Any | None = None,
                        noise_cfg: Mapping[str, Any] | None = None,
                        beatnotes: Mapping[str, np.ndarray] | None = None, snapshots: int = 8) -> np.ndarray:
    """Constant-delay ASD of η-level ``combination`` (composed with ξ/η here) from ``sources``.

    ``beatnotes`` for the clock may be (6, n) time series: |H|² is averaged over
    ``snapshots`` evenly spaced samples of them.
    """
    comb = on_carriers(combination)
    psd = np.zeros(np.shape(f))
    for src in sources:
        if src == "clock":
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
    from ..physics.instrument import simulate_measurements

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
    if fmin is None:
        fmin = max(1e-4, 8.0 / float(duration))
    orb = _crop(orbits, n)
    jit = _crop(jitter, n)
    ncfg = noise.resolve_config(sections.get("noise"))
    tcfg = dict(sections.get("ttl") or {})
    instrument_cfg = sections.get("instrument")
    icfg = merge("instrument", instrument_cfg)
    tdi = {**section_defaults("tdi"), **dict(sections.get("tdi") or {})}
    requirement_cfg = {**section_defaults("requirement"), **dict(sections.get("requirement") or {})}
    cat = load_catalogue(extra=list(tdi["catalogue_extra"])) if tdi["catalogue_extra"] else load_catalogue()
    settings = TdiSettings.from_config(tdi)
    ltt_links = orb["ltt"].sel(link=list(labels.LINKS))
    bias = orb["ranging_bias"].sel(link=list(labels.LINKS)).values

    def run(ncase: Mapping[str, Any], ttl_on: bool, use_bias: bool) -> xr.Dataset:
        meas = simulate_measurements(orb, jit, ncase, {**tcfg, "enabled": ttl_on}, instrument_cfg, seed)
        ltt = ltt_links.sel(time=meas["time"]).values + (bias[:, None] if use_bias else 0.0)
        return run_tdi(meas, ltt, fs, list(channels), settings, catalogue=cat)

    ttl_enabled = bool(tcfg.get("enabled", True))
    results: dict[str, xr.DataArray | None] = {}
    done: dict[tuple, xr.Dataset] = {}
    for case in CASES:
        if case == "total":
            key = ("total",)
            sources, ttl_on, use_bias = tuple(s for s in noise.SOURCES if ncfg[s]["enabled"]), ttl_enabled, tdi["use_ranging_bias"]
            ncase = ncfg
        else:
            sources = tuple(s for s in CASE_SOURCES[case] if ncfg[s]["enabled"])
            ttl_on = case == "ttl" and ttl_enabled
            use_bias = {"laser": False, "laser_bias": True}.get(case, bool(tdi["use_ranging_bias"]))
            if not sources and not ttl_on:
                results[case] = None
                continue
            key = (sources, ttl_on, use_bias)
            ncase = _only(ncfg, sources)
        if key not in done:
            done[key] = run(ncase, ttl_on, use_bias)
        var = "tdi_uncorrected" if case == "clock_uncorrected" else "tdi"
        results[case] = done[key][var]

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

    # analytic curves (constant delays: time averages over the simulated span)
    true_d = constant_delays(ltt_links.values)
    bias_d = {l: true_d[l] + b for l, b in zip(labels.LINKS, bias)}
    tdi_d = bias_d if tdi["use_ranging_bias"] else true_d
    beat = beatnote_frequencies(icfg["laser_offsets"], orb["ltt_rate"].sel(link=list(labels.LINKS)).values)
    analytic_cases = {"laser_bias": (("laser",), bias_d), "clock_uncorrected": (("clock",), tdi_d),
                      "readout": (READOUT_SOURCES, tdi_d), "optical": (("optical",), tdi_d),
                      "testmass": (("testmass",), tdi_d), "backlink": (("backlink",), tdi_d)}
    nf = freqs.size
    out_asd = np.full((len(CASES), len(channels), nf), np.nan)
    out_an = np.full_like(out_asd, np.nan)
    req = np.empty((len(channels), nf))
    for c, ch in enumerate(channels):
        comb = cat[ch]
        req[c] = requirement.per_link_asd(comb, freqs, tdi_d, requirement_cfg, f_min=ncfg["f_min"])
        for k, case in enumerate(CASES):
            if (case, ch) in asd:
                out_asd[k, c] = asd[case, ch]
            if case in analytic_cases and results.get(case) is not None:
                srcs, dly = analytic_cases[case]
                srcs = tuple(s for s in srcs if ncfg[s]["enabled"])
                out_an[k, c] = analytic_source_asd(comb, srcs, freqs, dly, true_d, ncfg, beat)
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
    attrs = {"duration": float(duration), "sampling_rate": fs, "seed": int(seed), "fmin": float(fmin),
             "fmax": float(fmax), "use_ranging_bias": int(bool(tdi["use_ranging_bias"])),
             "disabled_cases": ",".join(c for c, r in results.items() if r is None),
             "mean_ltt": float(np.mean(list(true_d.values())))}
    return xr.Dataset(data, coords=coords, attrs=attrs)
