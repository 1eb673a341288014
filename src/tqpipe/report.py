"""``results/summary.csv`` and ``results/claims.md`` from the estimate products (the claims: docs/stages.md).

Each claim of the paper is checked with the numbers of the run: PASS when the run agrees
with the claim, FAIL when it does not, and NOT EVALUATED when the config does not contain
the variants the claim needs. Nothing here is tuned; thresholds are stated in the text.
"""

from __future__ import annotations

import csv
import io as _io
import logging
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from .feasibility import bound_records
from .steps import logged

log = logging.getLogger(__name__)

SUMMARY_COLUMNS = ("mode", "modulation", "band", "channel", "condition_number", "coefficient_rms_error",
                   "max_residual_ratio", "passes", "max_residual_ratio_flat", "passes_flat", "fit_ok",
                   "failed_checks", "chi2_dof", "stationarity", "subtraction_gain", "subtraction_harm",
                   "sigma_prior_ratio", "regressor_noise_to_signal", "expected_attenuation", "predicted_projection",
                   "observed_projection", "edge", "dws_bias")

#: the convention every verdict uses, and why it is the paper's reading
CONVENTION = ("flat 0.3 pm/Hz^1/2 in X (`max_residual_ratio_flat`): the paper states its criterion as the "
              "level of the TTL residual noise in X itself (\"ensure that the TTL residual noise within the X "
              "combination remains below 0.3 pm/Hz^1/2\", and a 0.3 pm/Hz^1/2 reference threshold in its "
              "residual figures), with no transfer function or NSF")


@dataclass(frozen=True)
class Key:
    mode: str
    modulation: str
    channel: str
    band: str
    bias: bool = False

    @classmethod
    def parse(cls, stem: str, channels: list[str], bands: list[str]) -> "Key":
        """``single_off_C3_14_hf[_dwsbias]`` -> Key (channel and band names may hold '_')."""
        bias = stem.endswith("_dwsbias")
        if bias:
            stem = stem[: -len("_dwsbias")]
        mode, modulation, rest = stem.split("_", 2)
        for band in sorted(bands, key=len, reverse=True):
            if rest.endswith("_" + band):
                channel = rest[: -len(band) - 1]
                if channel in channels:
                    return cls(mode, modulation, channel, band, bias)
        raise ValueError(f"cannot parse estimate name {stem!r}")


def channel_links(channel: str, attrs: Mapping[str, Any] | None = None) -> int | None:
    """Link count of a channel family: the catalogue's count carried by the estimate product
    (``channel_links`` attribute of a search-found channel such as ``S16a``), else from a
    paper name (``C28_16`` -> 16), else None."""
    if attrs is not None and "channel_links" in attrs:
        return int(attrs["channel_links"])
    tail = channel.rsplit("_", 1)[-1]
    return int(tail) if tail.isdigit() and channel[0] == "C" else None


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
            "max_residual_ratio_flat": f"{float(ds.attrs['max_residual_ratio_flat']):.6g}",
            "passes_flat": str(bool(ds.attrs["passes_flat"])).lower(),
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


def _ratio(ds: xr.Dataset) -> float:
    """The verdict statistic: max residual over the flat 0.3 pm/Hz^1/2 in X (:data:`CONVENTION`)."""
    return float(ds.attrs["max_residual_ratio_flat"])


def _peak_frequency(ds: xr.Dataset) -> float:
    r = ds["residual_ratio_flat"].max(dim="channel")
    return float(ds["frequency"].values[int(np.argmax(r.values))])


def _fmt(ds: xr.Dataset) -> str:
    a = ds.attrs
    return (f"max residual / flat 0.3 pm {_ratio(ds):.3g} (peak at {_peak_frequency(ds):.3g} Hz; "
            f"/ 0.3 pm x NSF per link through X: {float(a['max_residual_ratio']):.3g}), "
            f"coefficient rms error {float(a['coefficient_rms_error']):.3g} m/rad "
            f"(truth rms {float(a['coefficient_rms_truth']):.3g}), regressor noise/signal after the null channel "
            f"{float(a['regressor_noise_to_signal_median']):.2g} (median) -> expected LS attenuation "
            f"{float(a['expected_attenuation_median']):.2f}, observed estimate/truth {float(a['observed_attenuation']):.2f}; "
            f"self-checks: chi2/dof {float(a['check_chi2']):.3g}, stationarity {float(a['check_stationarity']):.3g}, "
            f"subtraction gain {float(a['check_subtraction_gain']):.3g}, sigma/prior {float(a['check_sigma_prior']):.3g}, "
            f"condition {float(a['check_condition']):.3g}{_bound_text(ds)}")


def _bound_text(ds: xr.Dataset) -> str:
    """Whether the Cramér–Rao bound permits the requirement at this data length (estimation.bound)."""
    parts = []
    for r in bound_records(ds):
        what = "this band's fit" if r.bound == "band" else f"the {r.label} fit ({r.band[0]:g}–{r.band[1]:g} Hz)"
        need = "never (the sensing-noise floor alone is above it)" if not np.isfinite(r.days_flat) \
            else f"{r.days_flat:.3g} days"
        parts.append(f"{what}: {r.ratio_flat:.3g} x flat 0.3 pm, {'permits' if r.ratio_flat < 1 else 'does not permit'} "
                     f"the requirement at this length (floor {r.floor_ratio_flat:.3g}; needed: {need})")
    return ("; Cramér–Rao bound of " + "; of ".join(parts)) if parts else ""


def _unreliable(named: Mapping[str, xr.Dataset]) -> str | None:
    """Why a claim resting on these estimates cannot be judged (None if every fit passed its checks)."""
    bad = [f"{name}: {ds.attrs['failed_checks'].replace(';', ', ')}" for name, ds in named.items()
           if not int(ds.attrs["fit_ok"])]
    return ("fit self-checks failed (" + "; ".join(bad) + ")") if bad else None


def _judge(named: Mapping[str, xr.Dataset], holds: bool, evidence: str) -> tuple[str, str]:
    """PASS/FAIL, or UNRELIABLE with the failed checks put before the evidence."""
    why = _unreliable(named)
    if why:
        return "UNRELIABLE", f"{why}. Measured: {evidence}"
    return ("PASS" if holds else "FAIL"), evidence


def _rotation_error(ds: xr.Dataset, rotation: int) -> float:
    const = np.array([str(p).endswith("constant") for p in ds["param"].values])
    err = ds["rotation_estimate"].values[rotation, const] - ds["truth"].values[const]
    return float(np.sqrt(np.mean(err**2)))


@dataclass(frozen=True)
class Claim:
    """One claim judged on one set of estimates: its verdict, the evidence, and the number it
    rests on (``value``, what ``measure`` names; None when NOT EVALUATED)."""

    text: str
    verdict: str
    evidence: str
    measure: str
    value: float | None = None


#: what each claim's number is (the statistic the Monte Carlo summarises over seeds)
CLAIM_MEASURES = (
    "max residual / flat 0.3 pm, single_off_C3_12_hf",
    "lf / hf max residual ratio, single_off_C3_12",
    "smaller of hf and lf max residual / flat 0.3 pm, symmetric_off_C3_12",
    "max residual / flat 0.3 pm, symmetric_off_C3_14_hf",
    "max residual / flat 0.3 pm, symmetric_on_C3_12_hf",
    "largest factor between a 16-link channel's and C3^14's max residual (either way)",
    "largest change of an estimate under the DWS bias (sigma)",
)


#: the estimates (mode, modulation, channel, band) whose reach each claim's requirement verdict
#: rests on: the Cramér–Rao bound of these decides whether any estimator could meet it
#: (claim 2 compares bands, 6 compares channels, 7 is not about the requirement)
CLAIM_ESTIMATES = (
    (("single", "off", "C3_12", "hf"),),
    (("single", "off", "C3_12", "lf"),),
    (("symmetric", "off", "C3_12", "hf"), ("symmetric", "off", "C3_12", "lf")),
    (("symmetric", "off", "C3_14", "hf"),),
    (("symmetric", "on", "C3_12", "hf"),),
    (),
    (),
)


def bound_permits(estimates: Mapping[Key, xr.Dataset], claim: int) -> bool | None:
    """Whether the Cramér–Rao bound of the estimates claim ``claim`` (0-based) rests on permits
    the requirement (flat convention) at the simulated length; None without bounds."""
    named = [estimates.get(Key(*k, False)) for k in CLAIM_ESTIMATES[claim]]
    own = [[r for r in bound_records(ds) if r.bound == "band"] if ds is not None else [] for ds in named]
    if not named or not all(own):
        return None
    return all(r[0].ratio_flat < 1.0 for r in own)


def claims(estimates: Mapping[Key, xr.Dataset], duration: float) -> list[tuple[str, str, str]]:
    """(claim, verdict, evidence) for the seven claims of the paper (listed in docs/stages.md)."""
    return [(c.text, c.verdict, c.evidence) for c in evaluate_claims(estimates, duration)]


def evaluate_claims(estimates: Mapping[Key, xr.Dataset], duration: float) -> list[Claim]:
    """The seven claims of the paper judged on one run's (one seed's) estimates, with their numbers."""
    def get(mode, mod, ch, band, bias=False):
        return estimates.get(Key(mode, mod, ch, band, bias))

    out: list[Claim] = []

    def add(text, verdict, evidence, value=None):
        out.append(Claim(text, verdict, evidence, CLAIM_MEASURES[len(out)], None if value is None else float(value)))

    missing = "NOT EVALUATED"
    c1 = get("single", "off", "C3_12", "hf")
    text = "1. Single MOSA mode + high-frequency fit (C3^12): residual below the requirement."
    if c1 is None:
        add(text, missing, "needs single_off_C3_12_hf")
    else:
        add(text, *_judge({"single_off_C3_12_hf": c1}, _ratio(c1) < 1, _fmt(c1)), _ratio(c1))

    c2 = get("single", "off", "C3_12", "lf")
    if c1 is None or c2 is None:
        add("2. Single MOSA mode + low-frequency fit: worse than high frequency, notably near 0.02 Hz.",
            missing, "needs single_off_C3_12_hf and _lf")
    else:
        worse = _ratio(c2) > _ratio(c1)
        near = 0.005 <= _peak_frequency(c2) <= 0.08
        add("2. Single MOSA mode + low-frequency fit: worse than high frequency, notably near 0.02 Hz.",
            *_judge({"single_off_C3_12_lf": c2, "single_off_C3_12_hf": c1}, worse and near and _ratio(c2) > 1,
                    f"lf: {_fmt(c2)}; hf: max ratio {_ratio(c1):.3g}. PASS needs lf > hf, lf above the "
                    "requirement and its worst frequency within 0.005–0.08 Hz."), _ratio(c2) / _ratio(c1))

    sym = [get("symmetric", "off", "C3_12", b) for b in ("hf", "lf")]
    if any(s is None for s in sym):
        add("3. Symmetric mode + C3^12 (hf and lf): partly above the requirement.", missing,
            "needs symmetric_off_C3_12_hf and _lf")
    else:
        add("3. Symmetric mode + C3^12 (hf and lf): partly above the requirement.",
            *_judge({"symmetric_off_C3_12_hf": sym[0], "symmetric_off_C3_12_lf": sym[1]},
                    all(_ratio(s) > 1 for s in sym), f"hf: {_fmt(sym[0])}; lf: {_fmt(sym[1])}"),
            min(_ratio(s) for s in sym))

    c4 = get("symmetric", "off", "C3_14", "hf")
    c4b = get("symmetric", "off", "C3_12", "hf")
    if c4 is None or c4b is None:
        add("4. Symmetric mode + C3^14 (IVW over rotations): below the requirement; C3^12 with IVW: no marked gain.",
            missing, "needs symmetric_off_C3_14_hf and symmetric_off_C3_12_hf")
    else:
        ivw, r1 = float(c4b.attrs["coefficient_rms_error"]), _rotation_error(c4b, 0)
        gain = r1 / ivw if ivw > 0 else np.inf
        ok = _ratio(c4) < 1 and gain < 1.5
        add("4. Symmetric mode + C3^14 (IVW over rotations): below the requirement; C3^12 with IVW: no marked gain.",
            *_judge({"symmetric_off_C3_14_hf": c4, "symmetric_off_C3_12_hf": c4b}, ok,
                    f"C3^14: {_fmt(c4)}. C3^12 coefficient rms error: IVW {ivw:.3g} vs rotation r1 alone {r1:.3g} "
                    f"(gain {gain:.2f}; 'no marked gain' means < 1.5)."), _ratio(c4))

    c5 = get("symmetric", "on", "C3_12", "hf")
    text = "5. Symmetric mode + MOSA modulation + C3^12: below the requirement."
    if c5 is None:
        add(text, missing, "needs symmetric_on_C3_12_hf")
    else:
        add(text, *_judge({"symmetric_on_C3_12_hf": c5}, _ratio(c5) < 1, _fmt(c5)), _ratio(c5))

    sixteen = {k: v for k, v in estimates.items() if k.mode == "symmetric" and k.modulation == "off"
               and k.band == "hf" and not k.bias and channel_links(k.channel, v.attrs) == 16}
    if c4 is None or not sixteen:
        add("6. 16-link null channels: results close to C3^14.", missing,
            "needs symmetric_off_C3_14_hf and a 16-link channel (e.g. C28_16) in the same variant")
    else:
        parts, ok, worst = [], True, 1.0
        for k, ds in sorted(sixteen.items(), key=lambda kv: kv[0].channel):
            factor = _ratio(ds) / _ratio(c4)
            ok &= 0.5 <= factor <= 2.0
            worst = max(worst, factor, 1.0 / factor)
            parts.append(f"{k.channel}: max ratio {_ratio(ds):.3g} ({factor:.2f}x C3^14's {_ratio(c4):.3g})")
        named = {"symmetric_off_C3_14_hf": c4} | {f"symmetric_off_{k.channel}_hf": v for k, v in sixteen.items()}
        add("6. 16-link null channels: results close to C3^14.",
            *_judge(named, ok, "; ".join(parts) + ". 'Close' means within a factor 2 of C3^14's max residual/requirement."),
            worst)

    biased = [(k, v) for k, v in estimates.items() if k.bias]
    if not biased:
        add("7. A constant bias on the DWS readout does not change the estimates.", missing,
            "needs the dws_bias_check variant")
    else:
        k, ds = biased[0]
        ref = get(k.mode, k.modulation, k.channel, k.band)
        if ref is None:
            add("7. A constant bias on the DWS readout does not change the estimates.", missing,
                "needs the unbiased reference estimate")
        else:
            shift = np.abs(ds["estimate"].values - ref["estimate"].values) / ref["sigma"].values
            stem = f"{k.mode}_{k.modulation}_{k.channel}_{k.band}"
            add("7. A constant bias on the DWS readout does not change the estimates.",
                *_judge({stem: ref, f"{stem}_dwsbias": ds}, shift.max() < 1e-2,
                        f"bias {float(ds.attrs['dws_bias']):g} rad on every measured angle ({k.mode}, {k.modulation}, "
                        f"{k.channel}, {k.band}): largest change of an estimate {shift.max():.2g} sigma "
                        "(PASS below 0.01 sigma)."), shift.max())
    return out


@logged("claims")
def claims_markdown(estimates: Mapping[Key, xr.Dataset], duration: float, fs: float) -> str:
    lines = ["# Claims of the paper, checked with this run", "",
             f"Data: {duration / 3600:g} h at {fs:g} Hz per variant. Residual = TTL in X, Y, Z minus its "
             "estimate from the null channel (eq:deltaX_corr^TTL). Every verdict uses the requirement as a "
             f"{CONVENTION}. The stricter reading, 0.3 pm/Hz^1/2 x NSF single-link noise pushed through the "
             "same X evaluation, is quoted beside it. A verdict is PASS when this run agrees with the paper's "
             "claim, FAIL when it does not, and UNRELIABLE when an estimate it rests on fails a fit self-check "
             "(chi2/dof against the channel's own noise, stationarity of the fit residual, subtraction gain, "
             "sigma against the TTL prior, condition number; bounds in estimation.self_checks).", "",
             "| # | claim | verdict | evidence |", "|---|---|---|---|"]
    for n, (text, verdict, evidence) in enumerate(claims(estimates, duration), 1):
        lines.append(f"| {n} | {text.split('. ', 1)[1]} | **{verdict}** | {evidence} |")
    lines += ["", "Per-variant numbers: `summary.csv`; spectra: `estimates/*.nc`; figures: `figures/`.", ""]
    return "\n".join(lines)
