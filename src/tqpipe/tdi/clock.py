r"""Clock-noise correction for any catalogue combination (Hartwig & Bayle 2021, PRD 103 123027).

The derivation is in ``docs/clock.md``; measurements are in metres (cycles × WAVELENGTH),
beatnote and modulation frequencies in Hz, clock deviations in s.

Inputs (:class:`ClockInputs`, also what ``run_tdi`` reads from the measurement Dataset):

=====================  ============  =====================================================
name                   unit          meaning
=====================  ============  =====================================================
``isi_ij``             m             carrier ISI of MOSA ij (also used for ξ, η)
``rfi_ij``, ``tmi_ij`` m             carrier RFI, TMI
``isi_sb_ij``          m             sideband ISI (distant sideband × local sideband)
``rfi_sb_ij``          m             sideband RFI (only for ``reduce_modulation=True``)
``a_ij``               Hz            signed recorded rate of the carrier ISI beatnote
                                     (offsets and Doppler included), (n,) or scalar
``b_ij``               Hz            carrier RFI beatnote rate, ``b_ik = -b_ij``
``c_ij``               Hz            carrier TMI beatnote rate (= b_ij when TMI and RFI beat
                                     the same two lasers)
``nu_ij``              Hz            modulation (GHz sideband) frequency of MOSA ij, > 0
=====================  ============  =====================================================

Sign rule: a beatnote recorded at the signed rate F picks up :math:`-F q_i` (cycles) when
sampled by clock i.

Steps:

1. Inter-spacecraft clock differences (distant modulation frequency!)

   .. math:: r_{ij} = \frac{\mathrm{isi\_sb}_{ij} - \mathrm{isi}_{ij}}{\lambda\,\nu_{ji}}
             = D_{ij} q_j - q_i + D_{ij}M_{ji} - \tfrac{\nu_{ij}}{\nu_{ji}} M_{ij}.

2. Clock content of η: :math:`\eta_{ij} \supset -\alpha_{ij} q_i + D_{ij}(\beta_{ij} q_j)`
   with (left ij) :math:`\alpha = a_{ij} + \tfrac12(b_{ij}-c_{ij})`,
   :math:`\beta = \tfrac12(b_{jk}-b_{ji}) - \tfrac12(b_{ji}-c_{ji})`; (right ik)
   :math:`\alpha = a_{ik} + \tfrac12(b_{ik}-c_{ik}) + \tfrac12(b_{ij}-b_{ik})`,
   :math:`\beta = -\tfrac12(b_{ki}-c_{ki})`.

3. Reconstructed path of a chain :math:`\Pi = O_1\cdots O_m` with node path
   :math:`s_0\to\dots\to s_m=i`: :math:`T[\Pi] = \sum_l O_1\cdots O_{l-1}\rho(O_l)`,
   :math:`\rho(D_{xy}) = r_{xy}`, :math:`\rho(A_{xy}) = -A_{xy} r_{yx}`; telescoping gives
   :math:`T[\Pi] = \Pi q_i - q_{s_0}` for any delays.  :math:`R_{ij} = \sum_n c_n T[\Pi_n]`.

4. Validity: for each η and each start spacecraft s, :math:`\sum_{n:s_0(n)=s} c_n = 0`
   (and every chain connected, ending at i).  Then :math:`R_{ij} = P_{ij} q_i`.

5. Correction (samplewise weights before the chains, for drifting beatnotes):

   .. math:: C = \lambda\sum_{ij}\bigl\{R_{ij}[(\beta_{ij}-\alpha_{ij})\,r]
             + P_{ij}[\beta_{ij}\,r_{ij}]\bigr\},\qquad X_{\rm corr} = X - C.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from .. import labels
from ..constants import WAVELENGTH
from .combination import Combination, chain_path, measurement_link, split_operator
from .evaluate import as_delay_model, evaluate


@dataclass
class ClockValidity:
    """Result of the validity check of one combination."""

    name: str
    valid: bool
    problems: list[str] = field(default_factory=list)

    def __bool__(self) -> bool:
        return self.valid


def check_validity(combination: Combination, tol: float = 1e-12) -> ClockValidity:
    """Validity condition (step 4 above) for an η-level combination."""
    problems: list[str] = []
    for meas, poly in combination.items():
        link = measurement_link(meas)
        if not meas.startswith("eta_") or link is None:
            problems.append(f"{meas}: clock correction is defined for eta_ij measurements only")
            continue
        end = link[0]
        sums: dict[str, float] = {}
        for ch, c in poly.items():
            path = chain_path(ch, end)
            if path is None:
                problems.append(f"{meas}: chain [{', '.join(ch)}] is not connected / does not end at spacecraft {end}")
                continue
            sums[path[0]] = sums.get(path[0], 0.0) + c
        for s, v in sorted(sums.items()):
            if abs(v) > tol:
                problems.append(f"{meas}: coefficients of chains starting at spacecraft {s} sum to {v:g}, not 0")
    return ClockValidity(combination.name or "combination", not problems, problems)


def reconstruction(polynomial: Mapping[tuple[str, ...], float], end: str) -> Combination:
    r""":math:`R = \sum_n c_n T[\Pi_n]` as a combination of ``r_xy`` (step 3 above)."""
    comps: dict[str, dict[tuple[str, ...], float]] = {}
    for ch, c in polynomial.items():
        if chain_path(ch, end) is None:
            raise ValueError(f"chain [{', '.join(ch)}] is not connected to spacecraft {end}")
        for l, op in enumerate(ch):
            kind, link = split_operator(op)
            if kind == "D":
                key, chain, coef = f"r_{link}", ch[:l], c
            else:
                key, chain, coef = f"r_{link[::-1]}", ch[: l + 1], -c
            acc = comps.setdefault(key, {})
            acc[chain] = acc.get(chain, 0.0) + coef
    return Combination(comps).simplified()


def correction_combination(combination: Combination) -> Combination:
    r"""Step 5 as one combination over weighted clock differences.

    Keys ``wr_{ij}_{xy}`` stand for :math:`(\beta_{ij}-\alpha_{ij})\,r_{xy}` and
    ``br_{ij}`` for :math:`\beta_{ij} r_{ij}` (cycles); see :func:`weighted_inputs`.
    """
    out = Combination({})
    for meas, poly in combination.items():
        ij = measurement_link(meas)
        if not meas.startswith("eta_") or ij is None:
            raise ValueError(f"clock correction needs an eta-level combination; got measurement {meas!r}")
        R = reconstruction(poly, ij[0])
        out = out + R.renamed({f"r_{xy}": f"wr_{ij}_{xy}" for xy in labels.LINKS})
        out = out + Combination({f"br_{ij}": poly})
    return out.with_name(f"clock correction of {combination.name or 'combination'}")


def eta_clock_coefficients(a: Mapping[str, np.ndarray | float], b: Mapping[str, np.ndarray | float],
                           c: Mapping[str, np.ndarray | float] | None = None
                           ) -> tuple[dict[str, np.ndarray | float], dict[str, np.ndarray | float]]:
    r"""α_ij, β_ij (Hz) of :math:`\eta_{ij} \supset -\alpha q_i + D(\beta q_j)` (step 2 above)."""
    c = b if c is None else c
    alpha: dict[str, np.ndarray | float] = {}
    beta: dict[str, np.ndarray | float] = {}
    for m in labels.MOSAS:
        if labels.is_left(m):
            ij = m
            ji = labels.reverse(ij)
            jk = labels.adjacent_mosa(ji)
            alpha[ij] = a[ij] + 0.5 * (b[ij] - c[ij])
            beta[ij] = 0.5 * (b[jk] - b[ji]) - 0.5 * (b[ji] - c[ji])
        else:
            ik = m
            ij = labels.adjacent_mosa(ik)
            ki = labels.reverse(ik)
            alpha[ik] = a[ik] + 0.5 * (b[ik] - c[ik]) + 0.5 * (b[ij] - b[ik])
            beta[ik] = -0.5 * (b[ki] - c[ki])
    return alpha, beta


def clock_differences(measurements: Mapping[str, np.ndarray], nu: Mapping[str, float], *,
                      reduce_modulation: bool = False, ltt=None, fs: float | None = None,
                      order: int = 31) -> tuple[dict[str, np.ndarray], slice]:
    r""":math:`r_{ij}` (s) from carrier and sideband ISI (step 1 above).

    With ``reduce_modulation`` the RFI sidebands remove right-MOSA modulation noise
    (needs ``ltt``/``fs`` for the delayed ΔM_j; edges are cut, see the returned slice).
    """
    for m in labels.MOSAS:
        for key in (f"isi_{m}", f"isi_sb_{m}"):
            if key not in measurements:
                raise ValueError(f"clock correction needs measurement {key!r} (metres)")
        if m not in nu or not (np.isfinite(nu[m]) and nu[m] > 0):
            raise ValueError(f"modulation frequency of MOSA {m} missing or not positive: {nu.get(m)!r}")
    n = np.asarray(measurements[f"isi_{labels.MOSAS[0]}"]).shape[-1]
    diff = {m: (np.asarray(measurements[f"isi_sb_{m}"], float) - np.asarray(measurements[f"isi_{m}"], float))
            / WAVELENGTH for m in labels.MOSAS}  # cycles
    if not reduce_modulation:
        return {m: diff[m] / nu[labels.reverse(m)] for m in labels.MOSAS}, slice(0, n)
    for m in labels.MOSAS:
        for key in (f"rfi_{m}", f"rfi_sb_{m}"):
            if key not in measurements:
                raise ValueError(f"modulation reduction needs measurement {key!r} (metres)")
    if ltt is None:
        raise ValueError("modulation reduction needs the delays (ltt, fs)")
    dm = as_delay_model(ltt, fs)
    mod = {m: (np.asarray(measurements[f"rfi_sb_{m}"], float) - np.asarray(measurements[f"rfi_{m}"], float))
           / WAVELENGTH for m in labels.MOSAS}
    dM = {s: 0.5 * (mod[labels.right_mosa(s)] - mod[labels.left_mosa(s)]) for s in labels.SPACECRAFT}
    r: dict[str, np.ndarray] = {}
    sl_all = slice(0, n)
    delayed: dict[str, np.ndarray] = {}
    for ij in labels.LEFT_MOSAS:
        j = labels.emitter(ij)
        vals, sl = evaluate(Combination({"x": [(1.0, [f"D_{ij}"])]}, name=f"D_{ij} dM_{j}"),
                            {"x": dM[j]}, dm, None, order)
        delayed[ij] = (vals, sl)
        sl_all = slice(max(sl_all.start, sl.start), min(sl_all.stop, sl.stop))
    for m in labels.MOSAS:
        if labels.is_left(m):
            vals, sl = delayed[m]
            full = np.full(n, np.nan)
            full[sl] = vals
            r[m] = (diff[m] + full) / nu[labels.reverse(m)]
        else:
            r[m] = (diff[m] - dM[labels.receiver(m)]) / nu[labels.reverse(m)]
    return {m: v[sl_all] for m, v in r.items()}, sl_all


def weighted_inputs(r: Mapping[str, np.ndarray], alpha: Mapping[str, np.ndarray | float],
                    beta: Mapping[str, np.ndarray | float], keys) -> dict[str, np.ndarray]:
    """The series ``wr_{ij}_{xy} = (β_ij − α_ij) r_xy`` and ``br_{ij} = β_ij r_ij`` (cycles)."""
    out: dict[str, np.ndarray] = {}
    for key in keys:
        if key.startswith("wr_"):
            _, ij, xy = key.split("_")
            out[key] = (np.asarray(beta[ij]) - np.asarray(alpha[ij])) * r[xy]
        elif key.startswith("br_"):
            ij = key[3:]
            out[key] = np.asarray(beta[ij]) * r[ij]
        else:
            raise ValueError(f"unexpected clock-correction input {key!r}")
    return out


def _per_mosa(x, name: str, n: int) -> dict[str, np.ndarray | float]:
    """Accept mapping mosa -> array/scalar, or array (6,) / (6, n) in MOSAS order."""
    if isinstance(x, Mapping):
        missing = [m for m in labels.MOSAS if m not in x]
        if missing:
            raise ValueError(f"{name}: missing MOSAs {missing}")
        return {m: (np.asarray(x[m], float) if np.ndim(x[m]) else float(x[m])) for m in labels.MOSAS}
    arr = np.asarray(x, dtype=float)
    if arr.shape[0] != 6 or arr.ndim not in (1, 2) or (arr.ndim == 2 and arr.shape[1] != n):
        raise ValueError(f"{name}: expected shape (6,) or (6, {n}) in MOSAS order, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: contains NaN or inf")
    return {m: (arr[k] if arr.ndim == 2 else float(arr[k])) for k, m in enumerate(labels.MOSAS)}


@dataclass
class ClockInputs:
    """Beatnote and modulation frequencies for the correction (see module table)."""

    isi_frequency: object   # a_ij, Hz: mapping or (6,) / (6, n)
    rfi_frequency: object   # b_ij, Hz
    modulation_frequency: object  # nu_ij, Hz: mapping or (6,)
    tmi_frequency: object | None = None  # c_ij, Hz (default: = rfi_frequency)


def clock_correction(combination: Combination, measurements: Mapping[str, np.ndarray], inputs: ClockInputs,
                     ltt, fs: float | None = None, order: int = 31, *, reduce_modulation: bool = False,
                     require_valid: bool = True) -> tuple[np.ndarray, slice]:
    """Clock correction C (metres) of an η-level ``combination``; corrected = X − C.

    ``ltt`` is a :class:`DelayModel` or the (6, n) delays sampled at ``fs``. Returns (C on
    its valid range, slice of the input grid). Raises ``ValueError`` if the combination
    fails the validity condition and ``require_valid``.
    """
    v = check_validity(combination)
    if require_valid and not v:
        raise ValueError(f"{v.name} fails the clock-correction validity condition: " + "; ".join(v.problems))
    dm = as_delay_model(ltt, fs)
    n = dm.n
    a = _per_mosa(inputs.isi_frequency, "isi beatnote frequency", n)
    b = _per_mosa(inputs.rfi_frequency, "rfi beatnote frequency", n)
    c = _per_mosa(inputs.tmi_frequency, "tmi beatnote frequency", n) if inputs.tmi_frequency is not None else None
    nu = _per_mosa(inputs.modulation_frequency, "modulation frequency", n)
    nu = {m: float(np.mean(vv)) for m, vv in nu.items()}
    r, rsl = clock_differences(measurements, nu, reduce_modulation=reduce_modulation, ltt=dm, fs=dm.fs, order=order)
    alpha, beta = eta_clock_coefficients(a, b, c)

    def cut(x):
        return x[rsl] if np.ndim(x) else x

    alpha = {k: cut(x) for k, x in alpha.items()}
    beta = {k: cut(x) for k, x in beta.items()}
    corr = correction_combination(combination)
    series = weighted_inputs(r, alpha, beta, corr.measurements)
    sub = dm if (rsl.start == 0 and rsl.stop == n) else dm.sliced(rsl)
    vals, sl = evaluate(corr, series, sub, None, order)
    vals = vals * WAVELENGTH
    return vals, slice(rsl.start + sl.start, rsl.start + sl.stop)
