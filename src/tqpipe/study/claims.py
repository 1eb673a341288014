r"""The paper's seven claims judged on one run's estimates, in both readings of the requirement.

Every claim gets a verdict per convention (:data:`tqpipe.study.requirement.CONVENTIONS`) and an
overall one: PASS or FAIL when both agree, ``DEPENDS ON THE CONVENTION`` when they do not,
UNRELIABLE when an estimate it rests on fails a fit self-check, NOT EVALUATED when the run
lacks the variants it needs, NOT INFORMATIVE when the run cannot tell (claim 7 under linear
TTL). With ``requirement.convention`` set to one reading, the overall verdict is that
reading's. The statistic of every claim and the number that would flip it are stated in
``docs/claims.md``; nothing here is tuned.

A ratio is the largest residual/requirement over X, Y, Z and the ASD band (``max_residual_ratio``
per link × NSF, ``max_residual_ratio_flat``). The *spread* of a ratio is the seed-to-seed
scatter of that maximum: over the seeds of a Monte Carlo where one ran
(:func:`spread_claims`), otherwise the estimate's covariance propagated to the residual at the
peak (``spread_ratio`` of the product, :func:`tqpipe.study.product.peak_attrs`).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
import numpy as np
import xarray as xr

from .feasibility import worst_records
from .keys import Key, channel_links
from .requirement import CONVENTIONS, check_convention

log = logging.getLogger(__name__)

MISSING, UNRELIABLE, UNINFORMATIVE = "NOT EVALUATED", "UNRELIABLE", "NOT INFORMATIVE"
DEPENDS = "DEPENDS ON THE CONVENTION"

#: the paper's claims, in its order
TEXTS = (
    "1. Single MOSA mode + high-frequency fit (C3^12): residual below the requirement.",
    "2. Single MOSA mode + low-frequency fit: worse than high frequency, notably near 0.02 Hz.",
    "3. Symmetric mode + C3^12 (hf and lf): partly above the requirement, worse than the single mode.",
    "4. Symmetric mode + C3^14 (IVW over rotations): below the requirement; C3^12 with IVW: no marked gain.",
    "5. Symmetric mode + MOSA modulation + C3^12: below the requirement.",
    "6. 16-link null channels: results close to C3^14.",
    "7. A constant bias on the DWS readout does not change the estimates.",
)

#: what each claim's number is (the statistic the Monte Carlo summarises over seeds)
CLAIM_MEASURES = (
    "max residual / requirement, single_off_C3_12_hf",
    "lf / hf max residual ratio, single_off_C3_12",
    "smallest (symmetric - single) / spread over hf and lf, C3_12",
    "max residual / requirement, symmetric_off_C3_14_hf",
    "max residual / requirement, symmetric_on_C3_12_hf",
    "largest |16-link - C3^14| / spread of the max residual ratio",
    "largest change of an estimate under the DWS bias (sigma)",
)

#: the estimates (mode, modulation, channel, band) whose reach each claim's requirement verdict
#: rests on: the Cramér–Rao bound of these decides whether any estimator could meet it
#: (claim 2 compares bands, 3 modes, 6 channels, 7 is not about the requirement)
CLAIM_ESTIMATES = (
    (("single", "off", "C3_12", "hf"),),
    (("single", "off", "C3_12", "lf"),),
    (),
    (("symmetric", "off", "C3_14", "hf"),),
    (("symmetric", "on", "C3_12", "hf"),),
    (),
    (),
)

#: claim 6: "close" means a difference a seed-to-seed fluctuation reaches in 95 % of seeds
CLOSE_SIGMAS = 2.0
#: claim 7: a change below the estimate's own 1-sigma cannot be told from its noise
BIAS_SIGMAS = 1.0
#: claim 4: "no marked gain" of IVW over rotation r1 alone
MARKED_GAIN = 1.5
#: claim 2: "notably near 0.02 Hz"
NEAR_002_HZ = (0.005, 0.08)

_SUFFIX = {"per_link_nsf": "", "flat": "_flat"}


def ratio(ds: xr.Dataset, convention: str) -> float:
    """The verdict statistic: max residual over X, Y, Z / the requirement of ``convention``."""
    return float(ds.attrs["max_residual_ratio" + _SUFFIX[convention]])


def spread(ds: xr.Dataset, convention: str) -> float:
    """The estimate's covariance propagated to the residual at the peak, over the requirement."""
    return float(ds.attrs["spread_ratio" + _SUFFIX[convention]])


def peak_frequency(ds: xr.Dataset, convention: str) -> float:
    return float(ds["frequency"].values[int(ds.attrs["peak_frequency_index" + _SUFFIX[convention]])])


@dataclass(frozen=True)
class Claim:
    """One claim judged on one set of estimates: a verdict and number per convention, the
    evidence, and the overall verdict (:func:`overall`)."""

    text: str
    measure: str
    verdicts: Mapping[str, str]
    values: Mapping[str, float | None]
    evidence: str
    headline: str = "both"

    @property
    def verdict(self) -> str:
        return overall(self.verdicts, self.headline)

    @property
    def value(self) -> float | None:
        """The number of the headline convention (flat when both are shown)."""
        return self.values["flat" if self.headline == "both" else self.headline]


def overall(verdicts: Mapping[str, str], headline: str = "both") -> str:
    """PASS/FAIL when the conventions agree, else which one passes; a single ``headline``
    convention gives its own verdict."""
    if headline != "both":
        return verdicts[check_convention(headline)]
    values = set(verdicts.values())
    if len(values) == 1:
        return values.pop()
    for special in (UNRELIABLE, MISSING, UNINFORMATIVE):
        if special in values:
            return special
    passes = [c for c, v in verdicts.items() if v == "PASS"]
    return f"{DEPENDS} (passes {', '.join(passes)})" if passes else "FAIL"


def _unreliable(named: Mapping[str, xr.Dataset]) -> str | None:
    """Why a claim resting on these estimates cannot be judged (None if every fit passed its checks)."""
    bad = [f"{name}: {ds.attrs['failed_checks'].replace(';', ', ')}" for name, ds in named.items()
           if not int(ds.attrs["fit_ok"])]
    return ("fit self-checks failed (" + "; ".join(bad) + ")") if bad else None


@dataclass
class _Builder:
    """Collects the claims in order; every claim goes through :meth:`add` or :meth:`missing`."""

    headline: str
    out: list[Claim] = field(default_factory=list)

    def missing(self, needs: str) -> None:
        k = len(self.out)
        self.out.append(Claim(TEXTS[k], CLAIM_MEASURES[k], {c: MISSING for c in CONVENTIONS},
                              {c: None for c in CONVENTIONS}, needs, self.headline))

    def add(self, named: Mapping[str, xr.Dataset], judge: Callable[[str], tuple[bool, float, str]],
            shared: str = "") -> None:
        """``judge(convention) -> (holds, value, evidence)`` for each convention."""
        k = len(self.out)
        why = _unreliable(named)
        verdicts, values, parts = {}, {}, []
        for c in CONVENTIONS:
            holds, value, text = judge(c)
            verdicts[c] = UNRELIABLE if why else ("PASS" if holds else "FAIL")
            values[c] = float(value)
            parts.append(f"{c}: {text}")
        evidence = "; ".join(parts) + (f". {shared}" if shared else "")
        if why:
            evidence = f"{why}. Measured: {evidence}"
        self.out.append(Claim(TEXTS[k], CLAIM_MEASURES[k], verdicts, values, evidence, self.headline))

    def add_fixed(self, named: Mapping[str, xr.Dataset], verdict: str, value: float, evidence: str) -> None:
        """A claim whose verdict does not depend on the requirement (claim 7)."""
        k = len(self.out)
        why = _unreliable(named)
        if why:
            verdict, evidence = UNRELIABLE, f"{why}. Measured: {evidence}"
        self.out.append(Claim(TEXTS[k], CLAIM_MEASURES[k], {c: verdict for c in CONVENTIONS},
                              {c: float(value) for c in CONVENTIONS}, evidence, self.headline))


def _describe(ds: xr.Dataset, c: str) -> str:
    """The ratio of one estimate under convention ``c`` with where it peaks and its spread."""
    suffix = _SUFFIX[c]
    return (f"{ratio(ds, c):.3g} (in {ds.attrs['worst_channel' + suffix]} at {peak_frequency(ds, c):.3g} Hz, "
            f"spread {spread(ds, c):.2g})")


def _rotation_error(ds: xr.Dataset, rotation: int) -> float:
    const = np.array([str(p).endswith("constant") for p in ds["param"].values])
    err = ds["rotation_estimate"].values[rotation, const] - ds["truth"].values[const]
    return float(np.sqrt(np.mean(err**2)))


def evaluate_claims(estimates: Mapping[Key, xr.Dataset], duration: float, headline: str = "both") -> list[Claim]:
    """The seven claims of the paper judged on one run's (one seed's) estimates."""
    def get(mode, mod, ch, band, bias=False):
        return estimates.get(Key(mode, mod, ch, band, bias))

    b = _Builder(check_convention(headline))
    c1 = get("single", "off", "C3_12", "hf")
    _below(b, c1, "single_off_C3_12_hf")
    c2 = get("single", "off", "C3_12", "lf")
    if c1 is None or c2 is None:
        b.missing("needs single_off_C3_12_hf and _lf")
    else:
        lo, hi = NEAR_002_HZ

        def judge2(c):
            holds = ratio(c2, c) > ratio(c1, c) and ratio(c2, c) > 1 and lo <= peak_frequency(c2, c) <= hi
            return holds, ratio(c2, c) / ratio(c1, c), f"lf {_describe(c2, c)} vs hf {ratio(c1, c):.3g}"
        b.add({"single_off_C3_12_lf": c2, "single_off_C3_12_hf": c1}, judge2,
              f"PASS needs lf > hf, lf above the requirement and its peak within {lo:g}–{hi:g} Hz.")
    _claim3(b, get)
    _claim4(b, get)
    _below(b, get("symmetric", "on", "C3_12", "hf"), "symmetric_on_C3_12_hf")
    _claim6(b, estimates, get)
    _claim7(b, estimates, get)
    return [_with_bound(c, estimates, k) for k, c in enumerate(b.out)]


def _below(b: _Builder, ds: xr.Dataset | None, name: str) -> None:
    """A claim that the estimate ``name`` leaves its residual below the requirement (1, 5)."""
    if ds is None:
        b.missing(f"needs {name}")
        return
    b.add({name: ds}, lambda c: (ratio(ds, c) < 1, ratio(ds, c), _describe(ds, c)), "PASS needs the ratio below 1.")


def _with_bound(claim: Claim, estimates: Mapping[Key, xr.Dataset], k: int) -> Claim:
    """The claim with the Cramér–Rao bound of the estimates it rests on in its evidence."""
    parts = []
    for spec in CLAIM_ESTIMATES[k]:
        ds = estimates.get(Key(*spec, False))
        for r in worst_records(ds) if ds is not None else []:
            if r.bound != "band":
                continue
            days = {c: ("never (the floor alone is above it)" if not np.isfinite(d) else f"{d:.3g} days")
                    for c, d in (("per_link_nsf", r.days), ("flat", r.days_flat))}
            parts.append(f"{'_'.join(spec)}: {r.ratio:.3g} (per link) and {r.ratio_flat:.3g} (flat) in the worst "
                         f"channel {r.limiting}, floor {r.floor_ratio:.3g} / {r.floor_ratio_flat:.3g}; the "
                         f"requirement needs {days['per_link_nsf']} per link, {days['flat']} flat")
    if not parts:
        return claim
    return Claim(claim.text, claim.measure, claim.verdicts, claim.values,
                 claim.evidence + ". Cramér–Rao bound of this band's data over X, Y, Z: " + "; ".join(parts),
                 claim.headline)


def _difference(sym: xr.Dataset, single: xr.Dataset, c: str) -> tuple[float, float]:
    """(symmetric - single) ratio and the spread of that difference (the two spreads in quadrature)."""
    return ratio(sym, c) - ratio(single, c), float(np.hypot(spread(sym, c), spread(single, c)))


def _claim3(b: _Builder, get) -> None:
    bands = ("hf", "lf")
    sym = {band: get("symmetric", "off", "C3_12", band) for band in bands}
    single = {band: get("single", "off", "C3_12", band) for band in bands}
    if any(v is None for v in (*sym.values(), *single.values())):
        b.missing("needs symmetric_off_C3_12_hf/_lf and single_off_C3_12_hf/_lf")
        return

    def judge(c):
        parts, holds, worst = [], True, np.inf
        for band in bands:
            d, s = _difference(sym[band], single[band], c)
            holds &= ratio(sym[band], c) > 1 and d > s
            worst = min(worst, d / s if s > 0 else np.inf * np.sign(d))
            parts.append(f"{band} symmetric {ratio(sym[band], c):.3g} vs single {ratio(single[band], c):.3g} "
                         f"(difference {d:.3g}, spread {s:.2g})")
        return holds, worst, ", ".join(parts)
    named = {f"{m}_off_C3_12_{band}": d[band] for m, d in (("symmetric", sym), ("single", single)) for band in bands}
    b.add(named, judge, "PASS needs, in both bands, symmetric above the requirement and worse than single by more "
          "than the spread of the difference (the fit's covariance propagated to the residual, in quadrature).")


def _claim4(b: _Builder, get) -> None:
    c4, c4b = get("symmetric", "off", "C3_14", "hf"), get("symmetric", "off", "C3_12", "hf")
    if c4 is None or c4b is None:
        b.missing("needs symmetric_off_C3_14_hf and symmetric_off_C3_12_hf")
        return
    ivw, r1 = float(c4b.attrs["coefficient_rms_error"]), _rotation_error(c4b, 0)
    gain = r1 / ivw if ivw > 0 else np.inf
    b.add({"symmetric_off_C3_14_hf": c4, "symmetric_off_C3_12_hf": c4b},
          lambda c: (ratio(c4, c) < 1 and gain < MARKED_GAIN, ratio(c4, c), f"C3^14 {_describe(c4, c)}"),
          f"C3^12 coefficient rms error: IVW {ivw:.3g} vs rotation r1 alone {r1:.3g} (gain {gain:.2f}; "
          f"'no marked gain' means < {MARKED_GAIN:g}).")


def sixteen_link(estimates: Mapping[Key, xr.Dataset]) -> dict[Key, xr.Dataset]:
    """The symmetric, unmodulated hf estimates of 16-link channels (claim 6)."""
    return {k: v for k, v in sorted(estimates.items(), key=lambda kv: kv[0].channel)
            if k.mode == "symmetric" and k.modulation == "off" and k.band == "hf" and not k.bias
            and channel_links(k.channel, v.attrs) == 16}


def _claim6(b: _Builder, estimates, get) -> None:
    c4, sixteen = get("symmetric", "off", "C3_14", "hf"), sixteen_link(estimates)
    if c4 is None or not sixteen:
        b.missing("needs symmetric_off_C3_14_hf and a 16-link channel (e.g. C28_16) in the same variant")
        return

    def judge(c):
        parts, worst = [], 0.0
        for k, ds in sixteen.items():
            d, s = _difference(ds, c4, c)
            worst = max(worst, abs(d) / s if s > 0 else np.inf)
            parts.append(f"{k.channel} {ratio(ds, c):.3g} vs C3^14 {ratio(c4, c):.3g} (spread {s:.2g})")
        return worst <= CLOSE_SIGMAS, worst, ", ".join(parts)
    named = {"symmetric_off_C3_14_hf": c4} | {f"symmetric_off_{k.channel}_hf": v for k, v in sixteen.items()}
    b.add(named, judge, f"'Close' means within {CLOSE_SIGMAS:g} spreads of the difference (both fits' covariances "
          "propagated to the residual, in quadrature).")


def _claim7(b: _Builder, estimates, get) -> None:
    biased = [(k, v) for k, v in estimates.items() if k.bias]
    ref = get(biased[0][0].mode, biased[0][0].modulation, biased[0][0].channel, biased[0][0].band) if biased else None
    if not biased or ref is None:
        b.missing("needs the dws_bias_check variant and its unbiased reference estimate")
        return
    k, ds = biased[0]
    n = min(ref["estimate"].size, ds["estimate"].size)
    shift = float(np.max(np.abs(ds["estimate"].values[:n] - ref["estimate"].values[:n]) / ref["sigma"].values[:n]))
    stem = f"{k.mode}_{k.modulation}_{k.channel}_{k.band}"
    quadratic = float(ref.attrs.get("ttl_quadratic_magnitude", 0.0))
    text = (f"bias {float(ds.attrs['dws_bias']):g} rad on every measured angle ({k.mode}, {k.modulation}, {k.channel}, "
            f"{k.band}): largest change of an estimate {shift:.2g} sigma")
    if quadratic <= 0:
        b.add_fixed({stem: ref, f"{stem}_dwsbias": ds}, UNINFORMATIVE, shift,
                    text + ". Not informative under linear TTL: the band-pass removes a constant and TTL is linear in "
                    "the angles, so a DC bias cannot act (set ttl.quadratic to test it).")
        return
    b.add_fixed({stem: ref, f"{stem}_dwsbias": ds}, "PASS" if shift < BIAS_SIGMAS else "FAIL", shift,
                text + f" with second-order TTL of magnitude {quadratic:g} m/rad^2: in the closed loop the bias moves the "
                "true operating point by -b and the linear coupling by -2Qb (PASS below "
                f"{BIAS_SIGMAS:g} sigma).")


def bound_permits(estimates: Mapping[Key, xr.Dataset], claim: int) -> dict[str, bool] | None:
    """Per convention, whether the Cramér–Rao bound over X, Y, Z of the estimates claim
    ``claim`` (0-based) rests on permits the requirement at the simulated length; None without bounds."""
    named = [estimates.get(Key(*k, False)) for k in CLAIM_ESTIMATES[claim]]
    own = [[r for r in worst_records(ds) if r.bound == "band"] if ds is not None else [] for ds in named]
    if not named or not all(own):
        return None
    return {"per_link_nsf": all(r[0].ratio < 1.0 for r in own), "flat": all(r[0].ratio_flat < 1.0 for r in own)}


def spread_claims(per_seed: Mapping[int, Mapping[Key, xr.Dataset]]) -> dict[int, dict[str, tuple[str, str]]]:
    """Claims 3 and 6 (0-based 2 and 5) judged with the seed-to-seed spread of a Monte Carlo:
    per convention (verdict, evidence). The spread of a difference is the two ratios' standard
    deviations over seeds (ddof 1) in quadrature; differences are of the medians."""
    if len(per_seed) < 2:
        return {}
    out: dict[int, dict[str, tuple[str, str]]] = {}

    def series(key: Key, c: str) -> np.ndarray | None:
        vals = [ratio(est[key], c) for est in per_seed.values() if key in est]
        return np.array(vals) if len(vals) == len(per_seed) else None

    def compare(a: Key, b_: Key, c: str) -> tuple[float, float] | None:
        x, y = series(a, c), series(b_, c)
        if x is None or y is None:
            return None
        return float(np.median(x) - np.median(y)), float(np.hypot(np.std(x, ddof=1), np.std(y, ddof=1)))

    three = {}
    for c in CONVENTIONS:
        pairs = [compare(Key("symmetric", "off", "C3_12", band), Key("single", "off", "C3_12", band), c)
                 for band in ("hf", "lf")]
        if all(p is not None for p in pairs):
            holds = all(d > s for d, s in pairs)
            three[c] = ("PASS" if holds else "FAIL", ", ".join(f"{band}: median difference {d:.3g}, spread {s:.2g}"
                                                                for band, (d, s) in zip(("hf", "lf"), pairs)))
    if three:
        out[2] = three
    first = next(iter(per_seed.values()))
    six = {}
    for c in CONVENTIONS:
        pairs = [(k.channel, compare(k, Key("symmetric", "off", "C3_14", "hf"), c)) for k in sixteen_link(first)]
        if pairs and all(p is not None for _, p in pairs):
            holds = all(abs(d) <= CLOSE_SIGMAS * s for _, (d, s) in pairs)
            six[c] = ("PASS" if holds else "FAIL", ", ".join(f"{ch}: median difference {d:.3g}, spread {s:.2g}"
                                                              for ch, (d, s) in pairs))
    if six:
        out[5] = six
    return out


def verdict_table(claims: Sequence[Claim]) -> list[str]:
    """The claims as a markdown table: verdict per convention, the overall one, the evidence."""
    lines = ["| # | claim | per link x NSF | flat in X, Y, Z | overall | evidence |", "|---|---|---|---|---|---|"]
    for n, c in enumerate(claims, 1):
        lines.append(f"| {n} | {c.text.split('. ', 1)[1]} | {c.verdicts['per_link_nsf']} | {c.verdicts['flat']} | "
                     f"**{c.verdict}** | {c.evidence} |")
    return lines
