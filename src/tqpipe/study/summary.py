"""``results/summary.csv`` and ``results/claims.md`` from the estimate products (the claims: docs/claims.md).

The claims themselves are judged in :mod:`tqpipe.study.claims`; this module writes them down, with
the paper's passages for each reading of the requirement and where each reading is the
stricter one on this run's frequency grid.
"""

from __future__ import annotations

import csv
import io as _io
import logging
from collections.abc import Mapping

import xarray as xr

from . import requirement
from .claims import evaluate_claims, verdict_table
from .keys import Key
from ..steplog import logged

log = logging.getLogger(__name__)

SUMMARY_COLUMNS = ("mode", "modulation", "band", "channel", "condition_number", "coefficient_rms_error",
                   "max_residual_ratio", "passes", "worst_channel", "spread_ratio", "max_residual_ratio_flat",
                   "passes_flat", "worst_channel_flat", "spread_ratio_flat", "fit_ok", "failed_checks", "chi2_dof",
                   "stationarity", "subtraction_gain", "subtraction_harm", "sigma_prior_ratio",
                   "regressor_noise_to_signal", "expected_attenuation", "predicted_projection", "observed_projection",
                   "edge", "dws_bias")


def summary_rows(estimates: Mapping[Key, xr.Dataset]) -> list[dict]:
    rows = []
    for key in sorted(estimates, key=lambda k: (k.mode, k.modulation, k.band, k.channel, k.bias)):
        ds = estimates[key]
        rows.append({
            "mode": key.mode, "modulation": key.modulation, "band": key.band, "channel": key.channel,
            "condition_number": f"{float(ds.attrs['condition_number_max']):.6g}",
            "coefficient_rms_error": f"{float(ds.attrs['coefficient_rms_error']):.6g}",
            "max_residual_ratio": f"{float(ds.attrs['max_residual_ratio']):.6g}",
            "passes": str(bool(ds.attrs["passes"])).lower(),
            "worst_channel": str(ds.attrs["worst_channel"]),
            "spread_ratio": f"{float(ds.attrs['spread_ratio']):.6g}",
            "max_residual_ratio_flat": f"{float(ds.attrs['max_residual_ratio_flat']):.6g}",
            "passes_flat": str(bool(ds.attrs["passes_flat"])).lower(),
            "worst_channel_flat": str(ds.attrs["worst_channel_flat"]),
            "spread_ratio_flat": f"{float(ds.attrs['spread_ratio_flat']):.6g}",
            "fit_ok": str(bool(ds.attrs["fit_ok"])).lower(),
            "failed_checks": ds.attrs["failed_checks"],
            "chi2_dof": f"{float(ds.attrs['check_chi2']):.6g}",
            "stationarity": f"{float(ds.attrs['check_stationarity']):.6g}",
            "subtraction_gain": f"{float(ds.attrs['check_subtraction_gain']):.6g}",
            "subtraction_harm": f"{float(ds.attrs['check_subtraction_harm']):.6g}",
            "sigma_prior_ratio": f"{float(ds.attrs['check_sigma_prior']):.6g}",
            "regressor_noise_to_signal": f"{float(ds.attrs['regressor_noise_to_signal_median']):.6g}",
            "expected_attenuation": f"{float(ds.attrs['expected_attenuation_median']):.6g}",
            "predicted_projection": f"{float(ds.attrs['predicted_projection']):.6g}",
            "observed_projection": f"{float(ds.attrs['observed_projection']):.6g}",
            "edge": f"{float(ds.attrs['edge']):.6g}",
            "dws_bias": f"{float(ds.attrs['dws_bias']):.6g}",
        })
    return rows


@logged("summary table")
def summary_csv(estimates: Mapping[Key, xr.Dataset]) -> str:
    buf = _io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=SUMMARY_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(summary_rows(estimates))
    return buf.getvalue()


def claims(estimates: Mapping[Key, xr.Dataset], duration: float, headline: str = "both") -> list[tuple[str, str, str]]:
    """(claim, overall verdict, evidence) for the seven claims of the paper."""
    return [(c.text, c.verdict, c.evidence) for c in evaluate_claims(estimates, duration, headline)]


def stricter_text(ds: xr.Dataset, channel: str = "X") -> str:
    """Where on the run's grid each reading is the stricter one, in ``channel``."""
    f = ds["frequency"].values
    ranges = requirement.stricter_ranges(f, ds["requirement_asd"].sel(channel=channel).values,
                                         ds["requirement_flat_asd"].sel(channel=channel).values)
    parts = [f"{lo:.3g}–{hi:.3g} Hz: {'per link x NSF' if c == 'per_link_nsf' else 'flat'}" for lo, hi, c in ranges]
    return f"The stricter reading in {channel}, by frequency: " + "; ".join(parts) + "."


def wiener_lines(estimates: Mapping[Key, xr.Dataset]) -> list[str]:
    """With ``estimation.subtraction: wiener``: the optimal subtraction beside the paper's direct one,
    per estimate (an additional section; the verdicts above stay those of the paper's method)."""
    rows = [(key, ds) for key, ds in sorted(estimates.items(), key=lambda kv: (kv[0].mode, kv[0].modulation,
                                                                              kv[0].channel, kv[0].band, kv[0].bias))
            if ds.attrs.get("subtraction") == "wiener"]
    if not rows:
        return []
    lines = ["", "## Beyond the paper: the Wiener subtraction", "",
             "The verdicts above are of the paper's direct subtraction. The optimal frequency-dependent one, "
             "h(f) = S_TTL/(S_TTL + S_inj) (docs/estimation.md#wiener-subtraction), beside it: the largest residual "
             "over the requirement in each reading, and the largest rise of X, Y, Z over no subtraction at all "
             "(after/before; above 1 the subtraction made the channel worse somewhere).", "",
             "| estimate | per link x NSF: direct | wiener | flat: direct | wiener | after/before: direct | wiener |",
             "|---|---|---|---|---|---|---|"]
    for key, ds in rows:
        a = ds.attrs
        name = f"{key.mode}_{key.modulation}_{key.channel}_{key.band}" + ("_dwsbias" if key.bias else "")
        lines.append(f"| {name} | {a['max_residual_ratio']:.3g} | {a['max_residual_ratio_wiener']:.3g} | "
                     f"{a['max_residual_ratio_flat']:.3g} | {a['max_residual_ratio_flat_wiener']:.3g} | "
                     f"{a['after_over_before_max']:.3g} | {a['after_over_before_max_wiener']:.3g} |")
    return lines


@logged("claims")
def claims_markdown(estimates: Mapping[Key, xr.Dataset], duration: float, fs: float,
                    headline: str = "both") -> str:
    """``results/claims.md``: every claim's verdict in both readings of the requirement and overall."""
    judged = evaluate_claims(estimates, duration, headline)
    which = ("both readings: PASS or FAIL where they agree, otherwise DEPENDS ON THE CONVENTION naming the one that "
             "passes" if headline == "both" else f"the {headline} reading (requirement.convention)")
    lines = ["# Claims of the paper, checked with this run", "",
             f"Data: {duration / 3600:g} h at {fs:g} Hz per variant. Residual = TTL in X, Y, Z minus its estimate from "
             "the null channel (eq:deltaX_corr^TTL); a ratio is its largest value over X, Y, Z and the ASD band over "
             "the requirement. The paper's 0.3 pm/Hz^1/2 has two readings, and every claim is judged in each:", "",
             f"- **per link x NSF**: 0.3 pm/Hz^1/2 x NSF of independent noise in each of the six links, through the "
             f"channel's TDI response at the orbit's mean delays. {requirement.PASSAGES['per_link_nsf']}",
             f"- **flat**: 0.3 pm/Hz^1/2 in X, Y, Z themselves. {requirement.PASSAGES['flat']}", ""]
    some = next((ds for ds in estimates.values()), None)
    if some is not None:
        lines += [stricter_text(some), ""]
    lines += [f"The overall verdict follows {which}. UNRELIABLE: an estimate the claim rests on fails a fit "
              "self-check (bounds in estimation.self_checks); NOT INFORMATIVE: the run cannot tell. What each test "
              "computes and which number would flip it: docs/claims.md.", ""]
    lines += verdict_table(judged)
    lines += wiener_lines(estimates)
    lines += ["", "Per-variant numbers: `summary.csv`; spectra: `estimates/*.nc`; bounds: `feasibility.csv`; "
              "figures: `figures/`.", ""]
    return "\n".join(lines)
