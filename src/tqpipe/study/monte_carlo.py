"""Monte Carlo over seeds: the seed rule, the per-seed tables, pull calibration and claims over seeds.

Config ``monte_carlo: {enabled, seeds}``. A count N gives the seeds ``seed + 1, ..., seed + N``
(``seed`` the root seed); a list gives exactly those seeds. A Monte Carlo seed is the seed of
every stage after the orbits — closed-loop jitter (disturbances and DWS noise), the noise-only
jitter, measurements (instrument noise, TTL coefficients), TDI and estimation — while the
orbits and their ranging bias keep the root seed and are shared by every seed
(``docs/stages.md``, "Choices of the Monte Carlo").

The aggregation reads the estimate products of every seed keyed by
:class:`tqpipe.study.summary.Key`. Every estimator a product carries (``method_*`` variables with an
``estimator`` or ``method`` coordinate) is picked up, with every rotation ``combination``.
"""

from __future__ import annotations

import csv
import io as _io
import logging
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import xarray as xr

from typing import Any

from .claims import CLAIM_MEASURES, bound_permits, evaluate_claims, spread_claims
from ..config import ConfigError
from .feasibility import worst_records
from .keys import Key
from .requirement import CONVENTIONS

log = logging.getLogger(__name__)

#: largest seed a product can record (netCDF int64 attribute)
SEED_MAX = 2**63 - 1
#: a pull std over seeds in this range counts as a calibrated sigma (per-parameter summary)
PULL_STD_RANGE = (0.7, 1.4)
#: percentiles of the Monte Carlo intervals (a 90 % interval)
PERCENTILES = (5.0, 95.0)

ROW_COLUMNS = ("seed", "mode", "modulation", "channel", "band", "estimator", "combination", "primary",
               "max_residual_ratio", "passes", "max_residual_ratio_flat", "passes_flat", "coefficient_rms_error",
               "pull_mean", "pull_std", "fit_ok")
PULL_COLUMNS = ("seed", "variant", "channel", "band", "estimator", "combination", "param", "error", "sigma", "pull")


def seeds(config: Mapping) -> list[int]:
    """The Monte Carlo seeds of a validated config (the rule in the module docstring)."""
    spec = config["monte_carlo"]["seeds"]
    key = "invalid config key monte_carlo.seeds"
    if isinstance(spec, bool) or not isinstance(spec, (int, list, tuple)):
        raise ConfigError(f"{key}: {spec!r} is neither a count nor a list of seeds")
    if isinstance(spec, int):
        if spec < 1:
            raise ConfigError(f"{key}: {spec} seeds; give a count >= 1 or a list of seeds")
        out = [int(config["seed"]) + k for k in range(1, spec + 1)]
    else:
        out = [int(s) for s in spec]
        if not out:
            raise ConfigError(f"{key}: the list of seeds is empty")
        twice = sorted({s for s in out if out.count(s) > 1})
        if twice:
            raise ConfigError(f"{key}: seed(s) {twice} listed twice (each seed is one realisation)")
    bad = [s for s in out if not 0 <= s <= SEED_MAX]
    if bad:
        raise ConfigError(f"{key}: seed(s) {bad[:3]} outside 0..{SEED_MAX} (a count N gives root seed + 1..N, "
                          "which must fit a netCDF int64)")
    return out


def seed_config(config: Mapping, seed: int) -> dict:
    """The config of one Monte Carlo seed: the run's config with ``seed`` replaced. The orbit
    stage is never run with it (the orbits keep the root seed)."""
    return {**dict(config), "seed": int(seed)}


def estimator_dim(ds: xr.Dataset) -> str | None:
    """Name of the estimator coordinate of a product (``estimator`` or ``method``), if any."""
    return next((d for d in ("estimator", "method") if d in ds.coords), None)


def method_pairs(ds: xr.Dataset) -> list[tuple[str, str]]:
    """(estimator, combination) of every estimate a product carries ('' when it has no combination)."""
    dim = estimator_dim(ds)
    combos = [str(c) for c in ds["combination"].values] if "combination" in ds.coords else [""]
    if dim is None:
        return [(str(ds.attrs.get("estimator", "primary")), "")]
    return [(str(m), c) for m in ds[dim].values for c in combos]


def _method_var(ds: xr.Dataset, name: str, estimator: str, combination: str) -> np.ndarray | None:
    """``method_{name}`` at one estimator and combination, or None if the product lacks it."""
    var, dim = f"method_{name}", estimator_dim(ds)
    if dim is None or var not in ds:
        return None
    da = ds[var]
    sel = {k: v for k, v in ((dim, estimator), ("combination", combination)) if v != "" and k in da.dims}
    return np.asarray(da.sel(sel).values, dtype=float)


@dataclass(frozen=True)
class Stats:
    """One estimator and combination of one estimate product (one seed)."""

    estimate: np.ndarray
    truth: np.ndarray
    sigma: np.ndarray
    residual: np.ndarray       # (channel, frequency) residual ASD, m/Hz^1/2
    max_ratio: float
    max_ratio_flat: float
    coefficient_rms_error: float
    primary: bool              # the estimate that drives the subtraction

    @property
    def error(self) -> np.ndarray:
        return self.estimate - self.truth

    @property
    def pull(self) -> np.ndarray:
        """(estimate - truth) / sigma; NaN where sigma is not positive."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.sigma > 0, self.error / self.sigma, np.nan)


def method_stats(ds: xr.Dataset, estimator: str, combination: str) -> Stats:
    """:class:`Stats` of one (estimator, combination): the stored ``method_*`` values, each
    computed from the estimate and residual ASD where a product does not store it."""
    truth = np.asarray(ds["truth"].values, dtype=float)
    est = _method_var(ds, "estimate", estimator, combination)
    sigma = _method_var(ds, "sigma", estimator, combination)
    residual = _method_var(ds, "residual_asd", estimator, combination)
    est = np.asarray(ds["estimate"].values, dtype=float) if est is None else est
    sigma = np.asarray(ds["sigma"].values, dtype=float) if sigma is None else sigma
    residual = np.asarray(ds["residual_asd"].values, dtype=float) if residual is None else residual
    values = {}
    for name, req in (("max_residual_ratio", "requirement_asd"), ("max_residual_ratio_flat", "requirement_flat_asd")):
        stored = _method_var(ds, name, estimator, combination)
        values[name] = float(stored) if stored is not None else float((residual / ds[req].values).max())
    stored = _method_var(ds, "coefficient_rms_error", estimator, combination)
    const = np.array([str(p).endswith("constant") for p in ds["param"].values])
    rms = float(stored) if stored is not None else float(np.sqrt(np.mean((est - truth)[const] ** 2)))
    primary = estimator == str(ds.attrs.get("estimator", estimator)) and np.array_equal(est, ds["estimate"].values)
    return Stats(est, truth, sigma, residual, values["max_residual_ratio"], values["max_residual_ratio_flat"], rms,
                 bool(primary))


def _grid(per_seed: Mapping[int, Mapping[Key, xr.Dataset]]) -> list[Key]:
    """Estimates of the variant grid (the DWS-bias re-estimates only enter the claims)."""
    keys = {k for per in per_seed.values() for k in per if not k.bias}
    return sorted(keys, key=lambda k: (k.mode, k.modulation, k.channel, k.band))


def _f(x: float) -> str:
    return f"{x:.6g}"


def _table(columns: Sequence[str], rows: Iterable[Mapping]) -> str:
    buf = _io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(columns), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def _entries(per_seed: Mapping[int, Mapping[Key, xr.Dataset]]):
    """(seed, key, estimator, combination, dataset, Stats) of every estimate, in a fixed order."""
    for seed in sorted(per_seed):
        for key in _grid({seed: per_seed[seed]}):
            ds = per_seed[seed][key]
            for est, comb in method_pairs(ds):
                yield seed, key, est, comb, ds, method_stats(ds, est, comb)


def monte_carlo_csv(per_seed: Mapping[int, Mapping[Key, xr.Dataset]]) -> str:
    """``results/monte_carlo.csv``: one row per seed, variant, channel, band, estimator and combination."""
    rows = []
    for seed, key, est, comb, ds, st in _entries(per_seed):
        pull = st.pull
        rows.append({"seed": seed, "mode": key.mode, "modulation": key.modulation, "channel": key.channel,
                     "band": key.band, "estimator": est, "combination": comb,
                     "primary": str(st.primary).lower(), "max_residual_ratio": _f(st.max_ratio),
                     "passes": str(st.max_ratio < 1.0).lower(), "max_residual_ratio_flat": _f(st.max_ratio_flat),
                     "passes_flat": str(st.max_ratio_flat < 1.0).lower(),
                     "coefficient_rms_error": _f(st.coefficient_rms_error),
                     "pull_mean": _f(float(np.mean(pull))), "pull_std": _f(float(np.std(pull, ddof=1))),
                     "fit_ok": str(bool(int(ds.attrs["fit_ok"]))).lower()})
    return _table(ROW_COLUMNS, rows)


def pulls_csv(per_seed: Mapping[int, Mapping[Key, xr.Dataset]]) -> str:
    """``results/monte_carlo_pulls.csv``, long format: one row per seed, estimate and parameter."""
    rows = []
    for seed, key, est, comb, ds, st in _entries(per_seed):
        variant = f"{key.mode}_{key.modulation}"
        for name, err, sig, pull in zip(ds["param"].values, st.error, st.sigma, st.pull):
            rows.append({"seed": seed, "variant": variant, "channel": key.channel, "band": key.band,
                         "estimator": est, "combination": comb, "param": str(name), "error": _f(err),
                         "sigma": _f(sig), "pull": _f(pull)})
    return _table(PULL_COLUMNS, rows)


def pull_calibration(per_seed: Mapping[int, Mapping[Key, xr.Dataset]]) -> list[dict]:
    """Per variant, channel, band, estimator and combination: the pull std over seeds of each
    parameter (ddof 1) and the fraction of parameters whose pull std lies in :data:`PULL_STD_RANGE`."""
    pulls: dict[tuple, list[np.ndarray]] = {}
    for _seed, key, est, comb, _ds, st in _entries(per_seed):
        pulls.setdefault((f"{key.mode}_{key.modulation}", key.channel, key.band, est, comb), []).append(st.pull)
    lo, hi = PULL_STD_RANGE
    out = []
    for group, arrays in pulls.items():
        stack = np.array(arrays)
        std = np.std(stack, axis=0, ddof=1) if len(arrays) > 1 else np.full(stack.shape[1], np.nan)
        inside = (std >= lo) & (std <= hi)
        out.append({"group": group, "seeds": len(arrays), "params": stack.shape[1],
                    "in_range": int(inside.sum()), "fraction": float(inside.mean()),
                    "median_std": float(np.median(std)), "min_std": float(np.min(std)), "max_std": float(np.max(std))})
    return out


def interval(values: Sequence[float]) -> tuple[float, float, float]:
    """(median, 5th, 95th percentile) of finite ``values`` (NaN where there are none)."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if not v.size:
        return (np.nan, np.nan, np.nan)
    lo, hi = np.percentile(v, PERCENTILES)
    return float(np.median(v)), float(lo), float(hi)


VERDICTS = ("PASS", "FAIL", "UNRELIABLE", "NOT EVALUATED", "NOT INFORMATIVE")


def claims_over_seeds(per_seed: Mapping[int, Mapping[Key, xr.Dataset]], duration: float) -> list[dict]:
    """Each claim judged per seed with :func:`tqpipe.study.claims.evaluate_claims`, per convention: its
    statistic's median and 90 % interval over seeds, in how many seeds it holds (PASS), in how
    many the Cramér–Rao bound permits the requirement, and for claims 3 and 6 the verdict with
    the seed-to-seed spread (:func:`tqpipe.study.claims.spread_claims`)."""
    judged = {seed: evaluate_claims(per_seed[seed], duration) for seed in sorted(per_seed)}
    spread = spread_claims(per_seed)
    out = []
    for c, measure in enumerate(CLAIM_MEASURES):
        per = [judged[s][c] for s in judged]
        permits = [bound_permits(per_seed[s], c) for s in judged]
        conv = {}
        for name in CONVENTIONS:
            verdicts = [x.verdicts[name] for x in per]
            conv[name] = {"interval": interval([x.values[name] for x in per]),
                          "counts": {v: verdicts.count(v) for v in VERDICTS},
                          "bound": (sum(bool(p and p[name]) for p in permits), sum(p is not None for p in permits)),
                          "spread": spread.get(c, {}).get(name)}
        out.append({"text": per[0].text, "measure": measure, "seeds": len(per), "conventions": conv})
    return out


def _seed_verdict(c: Mapping[str, Any]) -> str:
    """A claim's verdict over the seeds in one convention: the spread verdict where it has one,
    else PASS if it holds in every judged seed, FAIL if in none, else the count."""
    if c["spread"] is not None:
        return c["spread"][0]
    counts = c["counts"]
    judged = counts["PASS"] + counts["FAIL"]
    if counts["NOT INFORMATIVE"] and not judged:
        return "NOT INFORMATIVE"
    if not judged:
        return "NOT EVALUATED"
    return "PASS" if counts["PASS"] == judged else "FAIL" if counts["PASS"] == 0 else f"{counts['PASS']} of {judged}"


def bounds_markdown(per_seed: Mapping[int, Mapping[Key, xr.Dataset]]) -> list[str]:
    """The Cramér–Rao bound over seeds per variant, channel and bound (fd's whole band, the fit band)."""
    groups: dict[tuple, list] = {}
    for seed in sorted(per_seed):
        for key, ds in per_seed[seed].items():
            if key.bias:
                continue
            for r in worst_records(ds):
                groups.setdefault((f"{key.mode}_{key.modulation}", key.channel, r.label), {})[seed] = r
    if not groups:
        return []
    lines = ["", "### Cramér–Rao bound over seeds", "",
             "Bound on the residual in the worst of X, Y, Z of any unbiased estimator (fd's Fisher matrix; `fd`: the "
             "whole band, a band name: data limited to that band) over the requirement in each reading, its "
             "sensing-noise floor, days of data to the requirement (inf: the floor alone is above it) and the "
             "achieved residual: median [90 %].", "",
             "| variant | channel | bound | reading | bound / requirement | floor / requirement | days to requirement "
             "| achieved (estimator) | bound permits it |", "|---|---|---|---|---|---|---|---|---|"]
    for group, per in sorted(groups.items()):
        vals = list(per.values())
        for name, attrs in (("per_link_nsf", ("ratio", "floor_ratio", "days", "achieved_ratio")),
                            ("flat", ("ratio_flat", "floor_ratio_flat", "days_flat", "achieved_ratio_flat"))):
            cells = []
            for a in attrs:
                med, lo, hi = interval([getattr(v, a) for v in vals])
                cells.append(f"{_g(med)} [{_g(lo)}–{_g(hi)}]")
            if all(not np.isfinite(getattr(v, attrs[2])) for v in vals):
                cells[2] = "inf in every seed"
            lines.append("| " + " | ".join(group) + f" | {name} | " + " | ".join(cells[:3]) +
                         f" | {cells[3]} ({vals[0].estimator}) | in {sum(getattr(v, attrs[0]) < 1 for v in vals)} of "
                         f"{len(vals)} seeds |")
    return lines


def projection_markdown(per_seed: Mapping[int, Mapping[Key, xr.Dataset]]) -> list[str]:
    """The mean over seeds of the LS estimate's projection on the truth against the mean
    multivariate errors-in-variables prediction (and the one-parameter approximation), per
    variant, channel and band whose subtracting estimate is LS."""
    groups: dict[tuple, list[tuple[float, float, float]]] = {}
    for seed in sorted(per_seed):
        for key, ds in per_seed[seed].items():
            if key.bias or str(ds.attrs.get("estimator")) != "ls":
                continue
            groups.setdefault((f"{key.mode}_{key.modulation}", key.channel, key.band), []).append(
                (float(ds.attrs["observed_projection"]), float(ds.attrs["predicted_projection"]),
                 float(ds.attrs["expected_attenuation_median"])))
    if not groups:
        return []
    lines = ["", "### Errors-in-variables bias over seeds", "",
             "LS estimate projected on the truth (θ̂·θ/θ·θ over the 24 constants) against the multivariate prediction "
             "(Σx + Σn)⁻¹ Σx θ of each seed and the one-parameter approximation 1/(1 + r): mean over seeds, and the "
             "standard error of the observed mean.", "",
             "| variant | channel | band | seeds | observed | predicted | observed − predicted | one-parameter |",
             "|---|---|---|---|---|---|---|---|"]
    for group, vals in sorted(groups.items()):
        obs, pred, scalar = (np.array(v) for v in zip(*vals))
        err = np.std(obs, ddof=1) / np.sqrt(obs.size) if obs.size > 1 else np.nan
        lines.append("| " + " | ".join(group) + f" | {obs.size} | {np.mean(obs):.3f} ± {_g(err)} | "
                     f"{_g(float(np.nanmean(pred))) if np.isfinite(pred).any() else '–'} | "
                     f"{_g(float(np.mean(obs - pred))) if np.isfinite(pred).all() else '–'} | {np.mean(scalar):.3f} |")
    return lines


def _g(x: float) -> str:
    return "–" if not np.isfinite(x) else f"{x:.3g}"


def monte_carlo_markdown(per_seed: Mapping[int, Mapping[Key, xr.Dataset]], duration: float,
                         rule: str) -> str:
    """``results/monte_carlo.md``: the claims over seeds, the headline numbers and the pull
    calibration per parameter (appended to ``claims.md``)."""
    n = len(per_seed)
    claims = claims_over_seeds(per_seed, duration)
    lines = ["## Monte Carlo over seeds", "",
             f"{n} seeds ({rule}); each draws the closed-loop disturbances and DWS noise, the noise-only loop, "
             "the instrument noise and the TTL coefficients from its own streams; the orbits and their ranging "
             "bias keep the root seed and are shared. Per-seed numbers: `monte_carlo.csv`; per parameter: "
             "`monte_carlo_pulls.csv`.", "",
             "### The claims over seeds", "",
             "Each claim is judged per seed exactly as the single run is in `claims.md`, in both readings of the "
             "requirement; its number's median and 90 % interval "
             f"({PERCENTILES[0]:g}–{PERCENTILES[1]:g} %) over the seeds that evaluate it. Claims 3 and 6 are judged "
             "over the seeds with the seed-to-seed spread (std over seeds, ddof 1) in place of the fit's covariance; "
             "the verdict over seeds of the others is PASS if the claim holds in every judged seed, FAIL if in none.",
             "", "| # | claim | reading | number | median | 90 % interval | holds in | other verdicts | over seeds | "
             "Cramér–Rao bound permits the requirement |", "|---|---|---|---|---|---|---|---|---|---|"]
    for k, c in enumerate(claims, 1):
        for name, conv in c["conventions"].items():
            med, lo, hi = conv["interval"]
            counts = conv["counts"]
            other = ", ".join(f"{v} {m}" for v, m in counts.items() if v != "PASS" and m) or "–"
            spread = f"{_g(lo)}–{_g(hi)}" if np.isfinite(med) else "–"
            yes, of = conv["bound"]
            bound = f"in {yes} of {of} seeds" if of else "–"
            over = _seed_verdict(conv) + (f" ({conv['spread'][1]})" if conv["spread"] else "")
            lines.append(f"| {k} | {c['text'].split('. ', 1)[1]} | {name} | {c['measure']} | {_g(med)} | {spread} | "
                         f"{counts['PASS']} of {c['seeds']} seeds | {other} | {over} | {bound} |")
    lines += ["", "### Headline numbers over seeds", "",
              "| variant | channel | band | estimator | combination | max residual / flat 0.3 pm: median [90 %] | "
              "/ 0.3 pm x NSF per link: median [90 %] | coefficient rms error (m/rad): median [90 %] | fit_ok |",
              "|---|---|---|---|---|---|---|---|---|"]
    groups: dict[tuple, list] = {}
    for _seed, key, est, comb, ds, st in _entries(per_seed):
        groups.setdefault((f"{key.mode}_{key.modulation}", key.channel, key.band, est, comb), []).append(
            (st, bool(int(ds.attrs["fit_ok"]))))
    for group, items in groups.items():
        cells = []
        for attr in ("max_ratio_flat", "max_ratio", "coefficient_rms_error"):
            med, lo, hi = interval([getattr(st, attr) for st, _ in items])
            cells.append(f"{_g(med)} [{_g(lo)}–{_g(hi)}]")
        ok = sum(flag for _, flag in items)
        lines.append("| " + " | ".join(group) + " | " + " | ".join(cells) + f" | {ok} of {len(items)} |")
    lines += bounds_markdown(per_seed)
    lines += projection_markdown(per_seed)
    lo, hi = PULL_STD_RANGE
    lines += ["", "### Pull calibration per parameter", "",
              f"Pull = (estimate − truth)/σ with the estimator's own σ; per parameter its std over the seeds "
              f"(ddof 1). A calibrated σ gives a pull std near 1: the table counts the 48 parameters whose "
              f"pull std lies in {lo:g}–{hi:g}" + (" (needs at least 2 seeds)." if n < 2 else "."), "",
              "| variant | channel | band | estimator | combination | seeds | pull std in range | "
              "median pull std | range |", "|---|---|---|---|---|---|---|---|---|"]
    for row in pull_calibration(per_seed):
        lines.append("| " + " | ".join(row["group"]) + f" | {row['seeds']} | {row['in_range']} of {row['params']} "
                     f"({row['fraction']:.0%}) | {_g(row['median_std'])} | "
                     f"{_g(row['min_std'])}–{_g(row['max_std'])} |")
    lines.append("")
    return "\n".join(lines)


def residual_band(datasets: Sequence[xr.Dataset]) -> xr.Dataset:
    """Median and 5–95 % band over seeds of the residual and TTL ASDs (channel, frequency) of one
    estimate, with the requirement curves of the first seed (the same for every seed)."""
    if not datasets:
        raise ValueError("residual_band: no estimate")
    freq = datasets[0]["frequency"].values
    if any(not np.array_equal(ds["frequency"].values, freq) for ds in datasets):
        raise ValueError("residual_band: the seeds' estimates have different frequency grids")
    out = {}
    for name in ("residual_asd", "ttl_asd"):
        stack = np.array([ds[name].values for ds in datasets])
        lo, hi = np.percentile(stack, PERCENTILES, axis=0)
        for suffix, arr in (("median", np.median(stack, axis=0)), ("low", lo), ("high", hi)):
            out[f"{name}_{suffix}"] = (("channel", "frequency"), arr)
    first = datasets[0]
    for name in ("requirement_asd", "requirement_flat_asd"):
        out[name] = (first[name].dims, first[name].values)
    ratios = [float(ds.attrs["max_residual_ratio_flat"]) for ds in datasets]
    med, lo, hi = interval(ratios)
    return xr.Dataset(out, coords={"channel": first["channel"].values, "frequency": freq},
                      attrs={"requirement_convention": first.attrs.get("requirement_convention", "both"),
                             "seeds": len(datasets), "ratio_flat_median": med, "ratio_flat_low": lo,
                             "ratio_flat_high": hi})
