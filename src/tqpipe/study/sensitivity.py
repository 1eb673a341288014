"""Sensitivity study: the claims and headline numbers over the sweep points (``docs/stages.md``).

Inputs are the estimate products of every point (the baseline = the main run) keyed by
:class:`tqpipe.study.summary.Key`; outputs are ``results/sensitivity.csv`` (one row per point and
variant), a markdown section saying per claim where in the swept space it holds, and the
figures (residual/requirement against each swept parameter, one panel per claim variant;
estimator comparison as residual ASDs).
"""

from __future__ import annotations

import csv
import io as _io
from collections.abc import Mapping, Sequence

import numpy as np
import xarray as xr

from ..estimation.estimators import ESTIMATORS
from .feasibility import worst_records
from .keys import Key
from .summary import claims
from .sweep import BASE, Point

#: the variant each claim is judged on (claim number -> (mode, modulation, channel, band))
CLAIM_VARIANTS = {
    1: ("single", "off", "C3_12", "hf"),
    2: ("single", "off", "C3_12", "lf"),
    3: ("symmetric", "off", "C3_12", "hf"),
    4: ("symmetric", "off", "C3_14", "hf"),
    5: ("symmetric", "on", "C3_12", "hf"),
    6: ("symmetric", "off", "C28_16", "hf"),
}

BASE_COLUMNS = ["point", "parameter", "value", "factor", "mode", "modulation", "channel", "band",
                "max_residual_ratio", "passes", "max_residual_ratio_flat", "passes_flat", "fit_ok", "failed_checks",
                "coefficient_rms_error", "coefficient_rms_truth",
                "condition_number", "regressor_noise_to_signal_median", "expected_attenuation", "observed_attenuation",
                "rx_tx_correlation_max_abs"]


def _point_info(label: str, points: Mapping[str, Point]) -> tuple[str, str, str]:
    if label == BASE:
        return "", "", "1"
    p = points[label]
    return p.parameter, f"{p.value:.6g}", f"{p.factor:.6g}"


def sensitivity_rows(estimates: Mapping[str, Mapping[Key, xr.Dataset]], points: Mapping[str, Point]
                     ) -> tuple[list[str], list[dict]]:
    """(columns, rows): every point and variant, with every estimator and combination."""
    methods: list[str] = []
    for per_point in estimates.values():
        for ds in per_point.values():
            for m in ds["estimator"].values if "estimator" in ds else []:
                if str(m) not in methods:
                    methods.append(str(m))
    extra = [f"{m}_{c}_{q}" for m in methods for c in ("ivw", "joint")
             for q in ("max_residual_ratio", "max_residual_ratio_flat", "coefficient_rms_error")]
    # the Cramér–Rao bound at every point: of the band's fit and, when it ran, of fd's
    bound_cols = [f"bound_{b}_{q}" for b in ("band", "fd")
                  for q in ("residual_ratio", "residual_ratio_flat", "days_to_requirement_flat")]
    rows = []
    for label in [BASE, *sorted(set(estimates) - {BASE})]:
        if label not in estimates:
            continue
        par, val, fac = _point_info(label, points)
        for key in sorted(estimates[label], key=lambda k: (k.mode, k.modulation, k.channel, k.band)):
            ds = estimates[label][key]
            row = {"point": label, "parameter": par, "value": val, "factor": fac, "mode": key.mode,
                   "modulation": key.modulation, "channel": key.channel, "band": key.band,
                   "max_residual_ratio": f"{float(ds.attrs['max_residual_ratio']):.6g}",
                   "passes": "true" if int(ds.attrs["passes"]) else "false",
                   "max_residual_ratio_flat": f"{float(ds.attrs['max_residual_ratio_flat']):.6g}",
                   "passes_flat": "true" if int(ds.attrs["passes_flat"]) else "false",
                   "fit_ok": "true" if int(ds.attrs["fit_ok"]) else "false",
                   "failed_checks": ds.attrs["failed_checks"],
                   "expected_attenuation": f"{float(ds.attrs['expected_attenuation_median']):.6g}",
                   "observed_attenuation": f"{float(ds.attrs['observed_attenuation']):.6g}",
                   "coefficient_rms_error": f"{float(ds.attrs['coefficient_rms_error']):.6g}",
                   "coefficient_rms_truth": f"{float(ds.attrs['coefficient_rms_truth']):.6g}",
                   "condition_number": f"{float(ds.attrs['condition_number_max']):.6g}",
                   "regressor_noise_to_signal_median": f"{float(ds.attrs.get('regressor_noise_to_signal_median', np.nan)):.6g}",
                   "rx_tx_correlation_max_abs": f"{float(ds.attrs.get('rx_tx_correlation_max_abs', np.nan)):.6g}"}
            for col in extra:
                m, c, q = col.split("_", 2)
                have = "estimator" in ds and m in ds["estimator"].values
                var = {"max_residual_ratio": "method_max_residual_ratio",
                       "max_residual_ratio_flat": "method_max_residual_ratio_flat",
                       "coefficient_rms_error": "method_coefficient_rms_error"}[q]
                row[col] = f"{float(ds[var].sel(estimator=m, combination=c)):.6g}" if have else ""
            records = {r.bound: r for r in worst_records(ds)}
            for col in bound_cols:
                b, q = col[len("bound_"):].split("_", 1)
                r = records.get(b)
                value = None if r is None else {"residual_ratio": r.ratio, "residual_ratio_flat": r.ratio_flat,
                                                "days_to_requirement_flat": r.days_flat}[q]
                row[col] = "" if value is None else f"{value:.6g}"
            rows.append(row)
    return BASE_COLUMNS + extra + bound_cols, rows


def sensitivity_csv(estimates: Mapping[str, Mapping[Key, xr.Dataset]], points: Mapping[str, Point]) -> str:
    columns, rows = sensitivity_rows(estimates, points)
    buf = _io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def claim_map(estimates: Mapping[str, Mapping[Key, xr.Dataset]], durations: Mapping[str, float]
              ) -> dict[str, list[tuple[str, str]]]:
    """point -> [(claim text, verdict)] for every point."""
    return {label: [(text, verdict) for text, verdict, _ in claims(per_point, durations[label])]
            for label, per_point in estimates.items()}


def sensitivity_markdown(estimates: Mapping[str, Mapping[Key, xr.Dataset]], points: Mapping[str, Point],
                         durations: Mapping[str, float]) -> str:
    """The claims section of the sweep: per claim the points where it holds, fails, or is not evaluated."""
    verdicts = claim_map(estimates, durations)
    labels = [BASE, *sorted(set(verdicts) - {BASE})]
    labels = [lb for lb in labels if lb in verdicts]
    n_claims = len(next(iter(verdicts.values())))
    lines = ["## Sensitivity: where in the swept space each claim holds", "",
             f"One-at-a-time sweep around the baseline ({durations.get(BASE, float('nan')) / 3600:g} h "
             f"unless the point says otherwise); {len(labels) - 1} points. Verdict PASS = this run "
             "agrees with the paper's claim at that point. Numbers per point and variant: "
             "`sensitivity.csv`.", ""]
    for c in range(n_claims):
        text = verdicts[labels[0]][c][0]
        by = {v: [lb for lb in labels if verdicts[lb][c][1] == v]
              for v in ("PASS", "FAIL", "UNRELIABLE", "NOT EVALUATED")}
        if by["PASS"] and not by["FAIL"]:
            where = "holds at every evaluated point"
        elif not by["PASS"]:
            where = "holds nowhere in the swept space" if by["FAIL"] else \
                "not evaluated by the sweep's estimates (see the main claims table)"
        else:
            where = "holds at " + ", ".join(f"`{lb}`" for lb in by["PASS"])
        lines.append(f"- **{text}** — {where}" + (f"; fails at {', '.join(f'`{lb}`' for lb in by['FAIL'])}"
                                                    if by["PASS"] and by["FAIL"] else "")
                     + (f"; not evaluated at {len(by['NOT EVALUATED'])} point(s)" if by["NOT EVALUATED"] and
                        (by["PASS"] or by["FAIL"]) else "")
                     + (f"; unreliable (a fit failed its self-checks) at {', '.join(f'`{lb}`' for lb in by['UNRELIABLE'])}"
                        if by["UNRELIABLE"] else "") + ".")
    lines += ["", "| point | " + " | ".join(str(c + 1) for c in range(n_claims)) + " |",
              "|---|" + "---|" * n_claims]
    for lb in labels:
        lines.append(f"| `{lb}` | " + " | ".join(v for _, v in verdicts[lb]) + " |")
    lines.append("")
    return "\n".join(lines)


def claim_variant_series(estimates: Mapping[str, Mapping[Key, xr.Dataset]], points: Mapping[str, Point]
                         ) -> dict[str, dict[str, list[tuple[float, float]]]]:
    """Panel title -> parameter -> [(factor, max residual/requirement)], the baseline at factor 1.

    One panel per claim variant that was estimated; a run without any (a reduced grid) gets one
    panel per estimated variant instead."""
    base = estimates.get(BASE, {})
    panels = {f"claim {c}: {' '.join(v)}": Key(*v) for c, v in CLAIM_VARIANTS.items() if Key(*v) in base}
    if not panels:
        panels = {" ".join((k.mode, k.modulation, k.channel, k.band)): k for k in sorted(
            base, key=lambda k: (k.mode, k.modulation, k.channel, k.band)) if not k.bias}
    params = sorted({p.parameter for p in points.values()})
    out: dict[str, dict[str, list[tuple[float, float]]]] = {}
    for title, key in panels.items():
        series = {}
        for par in params:
            pts = [(p.factor, float(estimates[lb][key].attrs["max_residual_ratio_flat"]))
                   for lb, p in points.items() if p.parameter == par and lb in estimates and key in estimates[lb]]
            if pts:
                series[par] = sorted(pts + [(1.0, float(base[key].attrs["max_residual_ratio_flat"]))])
        out[title] = series
    return out


def plot_sensitivity(series: Mapping[str, Mapping[str, Sequence[tuple[float, float]]]], path, dpi: int = 150):
    """One panel per claim variant: max residual/requirement against each swept parameter."""
    import matplotlib.pyplot as plt

    from ..plots.common import DOUBLE_WIDTH, save_figure

    if not series:
        raise ValueError("plot_sensitivity: no claim variant was estimated at any point")
    n = len(series)
    cols = min(3, n)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(DOUBLE_WIDTH, 2.8 * rows), squeeze=False)
    colours = plt.get_cmap("tab10")
    params = sorted({p for s in series.values() for p in s})
    for ax, (title, by_par) in zip(axes.flat, series.items()):
        for k, par in enumerate(params):
            if par in by_par:
                f, r = np.array(by_par[par]).T
                ax.loglog(f, r, "o-", color=colours(k % 10), ms=3, lw=1, label=par)
        ax.axhline(1.0, color="k", ls="--", lw=0.8)
        ax.set_title(title, fontsize=8)
        ax.set_xlabel("parameter / baseline")
        ax.set_ylabel("max residual / flat 0.3 pm/Hz$^{1/2}$")
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    axes.flat[0].legend()
    fig.tight_layout()
    return save_figure(fig, path, dpi=dpi)


def plot_estimator_comparison(datasets: Mapping[str, xr.Dataset], path, dpi: int = 150):
    """Residual ASD in X per estimator (IVW and joint), one panel per variant, with the requirement."""
    import matplotlib.pyplot as plt

    from ..plots.common import DOUBLE_WIDTH, requirement_lines, save_figure

    if not datasets:
        raise ValueError("plot_estimator_comparison: no estimate with several estimators")
    n = len(datasets)
    # one variant per row: each panel's legend (its own maxima) sits beside it, off the curves
    fig, axes = plt.subplots(n, 1, figsize=(DOUBLE_WIDTH, 3.0 * n), squeeze=False, sharey=True)
    # tab10 in the estimators' table order: ls blue, corrected orange, iv green, fd red
    colours = {m: plt.get_cmap("tab10")(k % 10) for k, m in enumerate(ESTIMATORS)}
    for ax, (title, ds) in zip(axes[:, 0], datasets.items()):
        f = ds["frequency"].values
        for m in ds["estimator"].values:
            for comb, ls in (("ivw", "-"), ("joint", ":")):
                r = ds["method_residual_asd"].sel(estimator=m, combination=comb, channel="X").values
                flat = float(ds["method_max_residual_ratio_flat"].sel(estimator=m, combination=comb))
                per_link = float(ds["method_max_residual_ratio"].sel(estimator=m, combination=comb))
                ax.loglog(f, r * 1e12, ls, color=colours.get(str(m), "k"), lw=1.1,
                          label=f"{m} {comb} (max {flat:.2g}x flat, {per_link:.2g}x per link)")
        requirement_lines(ax, ds, "X", 1e12)
        ax.set_title(title, fontsize=8)
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("TTL residual in X [pm/Hz$^{1/2}$]")
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    fig.subplots_adjust(left=0.1, right=0.55, top=1 - 0.35 / n, bottom=0.3 / n, hspace=0.45)  # legends at the right
    return save_figure(fig, path, dpi=dpi)
