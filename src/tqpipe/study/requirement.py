r"""The requirement on the TTL residual, in the paper's two readings, as deterministic curves.

The paper gives one number, 0.3 pm/Hz^1/2, and its text supports two readings of it:

``per_link_nsf``
    a single-link allocation: 0.3 pm/Hz^1/2 × NSF(f) of independent noise in each of the six
    η, pushed through the channel. The paper introduces the number as "the residual TTL
    noise, assigned post-processing" inside a budget whose every other entry is per link ×
    NSF, and its remark that the DWS sensing-noise term is "comparatively small" holds only
    per link. Its ASD in channel X is

    .. math:: R_X(f) = 0.3\,\mathrm{pm}\;\mathrm{NSF}(f)\,\Big(\sum_{ij} |\hat P^X_{\eta_{ij}}(f)|^2\Big)^{1/2},

    with :math:`\hat P` the combination's delay polynomials at the orbit's mean delays
    (:mod:`tqpipe.tdi.response`) and :math:`\mathrm{NSF} = \sqrt{1 + (f_k/\tilde f)^4}`.
``flat``
    the level of the residual in X itself: "the TTL residual noise within the X combination
    remains below 0.3 pm/Hz^1/2", drawn as a "reference threshold" in its figures.

Neither is stricter everywhere: X's response falls as :math:`(2\pi f L)^2` below ~0.1 Hz while
the NSF rises as :math:`f^{-2}` below the knee, so the per-link curve is the stricter one below
a few 10 mHz and near the nulls of X (multiples of 1/(2L) ≈ 0.866 Hz and their halves), and the
laxer one elsewhere in 0.1–1 Hz (``docs/requirement.md``).

No random numbers: the curves are analytic, put on the residual ASD's bins by averaging the
model PSD over the Fourier frequencies each bin averages (:func:`tqpipe.spectra.tdi_model_asd`).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..physics import noise
from ..spectra import tdi_model_asd
from ..tdi.response import constant_delays, independent_noise_power

log = logging.getLogger(__name__)

#: the two readings of the 0.3 pm/Hz^1/2 requirement, in the order the products store them
CONVENTIONS: tuple[str, ...] = ("per_link_nsf", "flat")
#: ``requirement.convention``: one of :data:`CONVENTIONS`, or both
CHOICES: tuple[str, ...] = ("both",) + CONVENTIONS

#: the paper's passages for each reading (quoted in claims.md)
PASSAGES: dict[str, str] = {
    "per_link_nsf": ("The paper introduces the number as \"the residual TTL noise, assigned post-processing, is "
                     "anticipated to be 0.3 pm/Hz^1/2\" in a noise budget whose every other allocation is per link x "
                     "NSF, and it calls the DWS sensing-noise term \"comparatively small\", which holds per link "
                     "only."),
    "flat": ("The paper asks \"that the TTL residual noise within the X combination remains below 0.3 pm/Hz^1/2\" "
             "and draws 0.3 pm/Hz^1/2 as the \"reference threshold\" in its residual figures."),
}

LABELS: dict[str, str] = {
    "per_link_nsf": "0.3 pm·NSF per link through the channel",
    "flat": "flat 0.3 pm/Hz^1/2 in the channel",
}


def check_convention(value: Any) -> str:
    """``requirement.convention`` checked: ``both``, ``per_link_nsf`` or ``flat``."""
    if value not in CHOICES:
        raise ValueError(f"requirement.convention must be one of {list(CHOICES)}, got {value!r}")
    return str(value)


def drawn(convention: str) -> tuple[str, ...]:
    """The conventions a figure draws and a headline uses for ``requirement.convention``."""
    return CONVENTIONS if check_convention(convention) == "both" else (convention,)


def per_link_psd(combination: Any, f: np.ndarray, delays: Any, level: float, f_knee: float,
                 f_min: float = noise.F_MIN) -> np.ndarray:
    """PSD (m²/Hz) in ``combination`` of ``level``·NSF(``f_knee``) independent noise in each η."""
    shape = level * noise.nsf(f, f_knee=f_knee, f_min=f_min)
    return shape**2 * independent_noise_power(combination, f, constant_delays(delays))


def per_link_asd(combination: Any, f: np.ndarray, delays: Any, section: Mapping[str, Any],
                 f_min: float = noise.F_MIN) -> np.ndarray:
    """ASD of the per-link requirement through ``combination`` at the frequencies ``f``
    (``section``: the ``requirement`` config section)."""
    return np.sqrt(per_link_psd(combination, f, delays, float(section["level"]), float(section["f_knee"]), f_min))


def curves_on_bins(combinations: Mapping[str, Any], delays: Any, n: int, fs: float, section: Mapping[str, Any],
                   asd_kw: Mapping[str, float]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Both requirement curves of every channel in ``combinations`` on the bins
    :func:`tqpipe.spectra.tdi_asd` gives a series of ``n`` samples.

    Returns ``(f, {"per_link_nsf": (channels, bins), "flat": (channels, bins)})``.
    """
    d = constant_delays(delays)
    level, knee = float(section["level"]), float(section["f_knee"])
    per_link = []
    f = None
    for comb in combinations.values():
        f, asd = tdi_model_asd(lambda x, c=comb: per_link_psd(c, x, d, level, knee), n, fs, **asd_kw)
        per_link.append(asd)
    per_link = np.array(per_link)
    flat = np.full_like(per_link, float(section["flat_level"]))
    log.info("requirement curves for %s on %d bins (mean delay %.6f s)", list(combinations), f.size,
             float(np.mean(list(d.values()))))
    return f, {"per_link_nsf": per_link, "flat": flat}


def stricter_ranges(f: np.ndarray, per_link: np.ndarray, flat: np.ndarray) -> list[tuple[float, float, str]]:
    """Contiguous frequency ranges of ``f`` with the convention whose curve is lower there."""
    f = np.asarray(f, dtype=float)
    which = np.where(np.asarray(per_link) < np.asarray(flat), "per_link_nsf", "flat")
    out: list[tuple[float, float, str]] = []
    start = 0
    for k in range(1, f.size + 1):
        if k == f.size or which[k] != which[start]:
            out.append((float(f[start]), float(f[k - 1]), str(which[start])))
            start = k
    return out


def ratios(residual: np.ndarray, curves: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Residual ASD (channels, bins) over each convention's curve."""
    return {c: np.asarray(residual) / curves[c] for c in CONVENTIONS}


def worst_channel(ratio: np.ndarray, channels: Sequence[str]) -> str:
    """The channel whose maximum ratio is largest."""
    return str(channels[int(np.argmax(np.max(ratio, axis=-1)))])
