"""The noise sources: one registry entry each (:data:`SOURCES`), with its spectrum
parameters and where its streams enter the measurements (:class:`Coupling`).

Adding a noise source is an entry here and its defaults (``level``, ``enabled``, optional
``f_knee``) under ``noise:`` in ``workflow/schemas/config.schema.yaml`` (the only place
defaults are written; ``tests/test_noise.py`` and ``tests/test_defaults.py`` check the two agree). Synthesis and spectra
(:mod:`tqpipe.physics.noise`), the config checks, the instrument
(:mod:`tqpipe.physics.instrument` adds exactly the couplings) and the noise budget
(:mod:`tqpipe.study.budget`: its cases and analytic transfers) read this table.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tqpipe.config import section_defaults
from tqpipe.constants import WAVELENGTH
from tqpipe.labels import MOSAS, SPACECRAFT, adjacent_mosa, receiver, reverse

__all__ = ["MEASUREMENTS", "INSTANCES", "Coupling", "NoiseSource", "SOURCES", "instance_of", "add_term"]

#: the ``noise:`` section's defaults, from the schema (the only place they are written)
_SCHEMA = section_defaults("noise")


#: the interferometric measurements of every MOSA ij (the variables the instrument writes)
MEASUREMENTS: tuple[str, ...] = ("isi_carrier", "tmi_carrier", "rfi_carrier",
                                 "isi_sideband", "tmi_sideband", "rfi_sideband")
#: which stream of a source a coupling takes, relative to the MOSA ij of the measurement
INSTANCES: dict[str, str] = {
    "ij": "this MOSA",
    "ik": "the other MOSA of spacecraft i",
    "ji": "the distant MOSA facing ij (its light, delayed by D_ij)",
    "i": "spacecraft i",
}


def instance_of(instance: str, mosa: str) -> tuple[str, tuple[str, ...]]:
    """(stream label, delay chain) of stream ``instance`` (:data:`INSTANCES`) as it reaches
    the measurements of MOSA ``mosa``: the distant MOSA's light arrives through ``D_mosa``."""
    if instance == "ij":
        return mosa, ()
    if instance == "ik":
        return adjacent_mosa(mosa), ()
    if instance == "ji":
        return reverse(mosa), (f"D_{mosa}",)
    if instance == "i":
        return receiver(mosa), ()
    raise ValueError(f"unknown stream instance {instance!r}; expected one of {sorted(INSTANCES)}")


def _beams(*ifos: str) -> tuple[str, ...]:
    """Carrier and sideband measurements of the interferometers ``ifos``, in that order."""
    return tuple(f"{ifo}_{beam}" for ifo in ifos for beam in ("carrier", "sideband"))


@dataclass(frozen=True)
class Coupling:
    """How the streams of a source enter the measurements of every MOSA ij.

    The instrument adds ``weight`` times stream ``instance`` (:data:`INSTANCES`) to each
    measurement in ``into``; with ``beatnote`` the stream is a timing deviation and enters
    as ``weight · λ · (beatnote frequency of that interferometer) · stream``. ``tag`` names
    a further independent stream per instance (``stream_rng(seed, source, tag, label)``),
    e.g. the optical noise of the TMI beside that of the ISI.
    """

    into: tuple[str, ...]
    weight: float = 1.0
    instance: str = "ij"
    tag: str = ""
    beatnote: bool = False

    def __post_init__(self) -> None:
        unknown = [m for m in self.into if m not in MEASUREMENTS]
        if unknown or self.instance not in INSTANCES:
            raise ValueError(f"coupling into {unknown or self.into} from instance {self.instance!r}: "
                             f"expected measurements of {MEASUREMENTS} and an instance of {sorted(INSTANCES)}")


@dataclass(frozen=True)
class NoiseSource:
    """One entry of :data:`SOURCES`.

    ``shape`` selects the frequency dependence of the native ASD (``level`` times):

    * ``"nsf4"``: sqrt(1 + (f_knee/f̃)^4) — the paper's NSF for f_knee = 4 mHz;
    * ``"nsf2"``: sqrt(1 + (f_knee/f̃)^2) — the test-mass acceleration shape;
    * ``"flicker"``: sqrt(1 Hz / f̃) — the USO fractional frequency.

    The generated quantity is ``scale`` times the native quantity integrated
    ``integrations`` times (leaky integrator at f_min). ``couplings`` say where its streams
    enter the measurements (the instrument adds exactly these, the noise budget reads them
    for its analytic transfers); ``budget_case`` is the noise-budget case that runs the
    source alone (sources sharing one run together; default: its name).
    """

    name: str
    long_name: str
    shape: str
    level: float            # default level, in level_unit
    level_unit: str         # unit of `level` (= native ASD unit at the reference)
    native_unit: str        # unit of the native quantity
    unit: str               # unit of the generated series
    integrations: int       # 0, 1 or 2
    scale: float            # constant factor native -> generated (WAVELENGTH for the laser)
    f_knee: float | None    # default knee (Hz); None for shapes without one
    labels: tuple[str, ...]  # instances: MOSAs or spacecraft
    reference: str
    couplings: tuple[Coupling, ...] = ()
    budget_case: str = ""

    def __post_init__(self) -> None:
        per_sc = [c.instance for c in self.couplings if (c.instance == "i") != (self.labels == SPACECRAFT)]
        if per_sc:
            raise ValueError(f"noise source {self.name!r}: instances {per_sc} do not match its labels {self.labels}")

    @property
    def case(self) -> str:
        """The noise-budget case of the source (:attr:`budget_case`, else its name)."""
        return self.budget_case or self.name

    @property
    def asd_unit(self) -> str:
        """Unit of :func:`asd_model` (generated quantity per sqrt(Hz))."""
        return f"{self.unit}/Hz^1/2"

    @property
    def native_asd_unit(self) -> str:
        return f"{self.native_unit}/Hz^1/2" if self.native_unit != "1" else "1/Hz^1/2"


def _level(name: str) -> float:
    return float(_SCHEMA[name]["level"])


def _knee(name: str) -> float | None:
    return float(_SCHEMA[name]["f_knee"]) if "f_knee" in _SCHEMA[name] else None


def _readout(ifo: str, beam: str) -> NoiseSource:
    name = f"readout_{ifo}_{beam}"
    return NoiseSource(
        name=name,
        long_name=f"{ifo.upper()} {beam} readout noise (optical path length)",
        shape="nsf4", level=_level(name), level_unit="m/Hz^1/2", native_unit="m", unit="m",
        integrations=0, scale=1.0, f_knee=_knee(name), labels=MOSAS,
        reference="paper, TDI setup: S_ro" + (",sb" if beam == "sideband" else "") + f"^{ifo}",
        couplings=(Coupling((f"{ifo}_{beam}",)),),
        budget_case="readout" if beam == "carrier" else "readout_sideband",
    )


#: registry of noise sources, keyed by name (the key under ``noise:`` in the config; its
#: defaults are the schema's). Its order is the order in which the instrument adds the
#: streams to a measurement (float summation: the products depend on it; a new source goes
#: last). The lasers are added after the anti-aliasing filter (physics-rate path); clock and
#: modulation also enter the sidebands through one timing term (``docs/clock.md``,
#: ``tqpipe.physics.instrument._sideband_timing``), which is not split stream by stream.
SOURCES: dict[str, NoiseSource] = {
    s.name: s
    for s in [
        NoiseSource(
            name="laser", long_name="laser frequency noise (phase as optical path length)",
            shape="nsf4", level=_level("laser"), level_unit="Hz/Hz^1/2", native_unit="Hz", unit="m",
            integrations=1, scale=WAVELENGTH, f_knee=_knee("laser"), labels=MOSAS,
            reference="paper, TDI setup: S_nu^1/2 = 30 Hz/Hz^1/2 NSF; six independent lasers",
            # isi_ij = D_ij p_ji - p_ij, tmi_ij = rfi_ij = p_ik - p_ij
            couplings=(Coupling(_beams("isi"), -1.0), Coupling(_beams("isi"), 1.0, "ji"),
                       Coupling(_beams("rfi", "tmi"), -1.0), Coupling(_beams("rfi", "tmi"), 1.0, "ik")),
        ),
        NoiseSource(
            name="testmass", long_name="test-mass acceleration noise (as displacement)",
            shape="nsf2", level=_level("testmass"), level_unit="m s^-2/Hz^1/2", native_unit="m s^-2",
            unit="m", integrations=2, scale=1.0, f_knee=_knee("testmass"), labels=MOSAS,
            reference="paper, TDI setup: S_TM^1/2 = 1 fm s^-2/Hz^1/2 sqrt(1 + (0.1 mHz/f)^2)",
            couplings=(Coupling(_beams("tmi"), -2.0),),  # the beam reflects off the test mass
        ),
        NoiseSource(
            name="backlink", long_name="backlink (fibre) noise (optical path length)",
            shape="nsf4", level=_level("backlink"), level_unit="m/Hz^1/2", native_unit="m", unit="m",
            integrations=0, scale=1.0, f_knee=_knee("backlink"), labels=MOSAS,
            reference="lisainstrument 2.3 defaults: backlink_asds = 3e-12 m/Hz^1/2, "
                      "backlink_fknees = 2e-3 Hz, PSD A^2 (1 + (f_knee/f)^4)",
            couplings=(Coupling(_beams("tmi", "rfi")),),  # identical in both: it cancels in xi
        ),
        NoiseSource(
            name="optical", long_name="polarisation and stray-light noise (optical path length)",
            shape="nsf4", level=_level("optical"), level_unit="m/Hz^1/2", native_unit="m", unit="m",
            integrations=0, scale=1.0, f_knee=_knee("optical"), labels=MOSAS,
            reference="paper, TDI setup: S_opt^1/2 = 0.2 pm/Hz^1/2 NSF",
            couplings=(Coupling(_beams("isi")), Coupling(_beams("tmi"), tag="tmi"),
                       Coupling(_beams("rfi"), tag="rfi")),
        ),
        _readout("isi", "carrier"),
        _readout("tmi", "carrier"),
        _readout("rfi", "carrier"),
        _readout("isi", "sideband"),
        _readout("tmi", "sideband"),
        _readout("rfi", "sideband"),
        NoiseSource(
            name="clock", long_name="USO clock timing deviation q",
            shape="flicker", level=_level("clock"), level_unit="1/Hz^1/2", native_unit="1", unit="s",
            integrations=1, scale=1.0, f_knee=_knee("clock"), labels=SPACECRAFT,
            reference="paper, TDI setup: S_u^1/2 = 7e-14/Hz^1/2 sqrt(1 Hz/f) (fractional frequency)",
            couplings=(Coupling(_beams("isi", "tmi", "rfi"), -1.0, "i", beatnote=True),),
        ),
        NoiseSource(
            name="modulation", long_name="sideband modulation timing jitter M",
            shape="nsf4", level=_level("modulation"), level_unit="1/Hz^1/2", native_unit="1", unit="s",
            integrations=1, scale=1.0, f_knee=_knee("modulation"), labels=MOSAS,
            reference="paper, TDI setup: S_m^1/2 = 2.7e-14/Hz^1/2 NSF (fractional frequency)",
        ),
    ]
}


def add_term(acc: np.ndarray | None, weight: float, x: np.ndarray) -> np.ndarray:
    """``acc + weight·x``, as the instrument adds a coupling: the first term alone when
    ``acc`` is None, and weight 1 adds ``x`` itself (the products' float operations)."""
    term = x if weight == 1.0 else weight * x
    return term if acc is None else acc + term
