"""Closed-loop drag-free and pointing control: correlated pointing jitter (DESIGN §4.2).

Per satellite a linear, small-angle rigid-body model sampled at ``fs`` (zero-order hold):

* satellite roll θ_S, pitch η_S, yaw φ_S (paper sign: the attitude of S relative to S*, so
  that ``eq:jitter2DWS`` reads φ^DWS = φ_S − Δψ) with inertia ``inertia_sc``;
* one MOSA degree μ: ``single`` mode μ = Δψ1 (left MOSA rotates, right MOSA locked, the
  motor's reaction acts on the satellite yaw); ``symmetric`` mode μ = q = Δψ1 = −Δψ2 (one
  differential degree, inertia 2·J_m, internal to the satellite, decoupled from the yaw).

The mode constraint is mechanical. With the physical coordinates (Φ, α1, α2) = (satellite
yaw, left and right MOSA angle relative to the satellite) the mass matrix is
``M = [[J_z, J_m, J_m], [J_m, J_m, 0], [J_m, 0, J_m]]`` (J_z the whole satellite, MOSAs
included); the free deviations ζ = (φ_S, μ) enter as Q = Q_ref(t) + E ζ and obey
``EᵀME ζ'' = Eᵀ(F − M Q_ref'')``. The reference Q_ref carries the breathing-driven set-points
(single: the rotating MOSA follows the full breathing angle and the satellite yaw follows
the locked MOSA's beam; symmetric: each MOSA half of it) and the optional modulation.

Measurement: the four DWS angles from ``eq:jitter2DWS`` with the actual opening angles
(set-points) plus white sensing noise; attitude determination ``eq:singleTransform`` /
``eq:symTransform``; one PID-with-lead controller per channel, Tustin-discretised, with
``computation_delay`` samples of delay. The closed loop is built with python-control
(:func:`closed_loop`) for margins, spectral radius, analytic spectra and the scipy
reference; the long run uses a numba kernel of the same matrices (:func:`simulate_satellite`),
which also handles the slowly time-varying DWS kinematics.

Modulation (``modulation=True``): a sinusoid of ``modulation.amplitude`` at
``modulation.frequency`` is added to each of the six MOSA yaw set-points (distinct phases,
quadrature within a satellite). It is executed as a commanded (feed-forward) motion of each
MOSA: the MOSA motor/fine actuator realises it exactly, its reaction torque on the satellite
yaw is a disturbance for the yaw loop, and the feedback loops compare the DWS readouts with
the commanded set-point, so they do not fight it. The modulation therefore appears in
``mosa_yaw`` and in the true and measured DWS yaws of all six MOSAs, whatever the mode.
"""

from __future__ import annotations

import copy
import functools
import json
import math
from collections.abc import Mapping
from typing import Any

import control as ct
import numpy as np
import xarray as xr
from numba import njit
from scipy import signal

from . import labels
from .rng import stream_rng

MODES: tuple[str, ...] = ("symmetric", "single")
LOOPS: tuple[str, ...] = ("roll", "pitch", "yaw", "mosa")
AXES: tuple[str, ...] = ("roll", "pitch", "yaw")

#: Defaults of the ``closed_loop:`` config section (every design number of the model).
DEFAULTS: dict[str, Any] = {
    "transient": 500.0,                      # s simulated before t = 0 and discarded
    "inertia_sc": [583.0, 583.0, 1125.0],    # kg m^2 roll, pitch, yaw (whole satellite)
    "inertia_mosa": 1.55,                    # kg m^2 MOSA yaw
    "crossover_sc": 0.05,                    # Hz, roll / pitch / yaw loops
    "crossover_mosa": 0.1,                   # Hz, MOSA loop
    "lead_ratio": 10.0,                      # a: lead zero at wc/sqrt(a), pole at wc*sqrt(a)
    "integrator_ratio": 10.0,                # integrator corner = crossover / ratio
    "computation_delay": 1,                  # samples between measurement and actuation
    "attitude_determination": "nominal",     # nominal (paper matrices) | actual (actual psi)
    "locked_opening_angle": 30.0,            # deg, |opening angle| of the locked MOSA (single)
    "breathing_feedforward": False,          # feed the breathing set-point torques forward
    "correlation_band": [0.1, 1.0],          # Hz, band of the reported DWS-yaw correlation
    "thruster": {"enabled": True, "force_asd": 1.0e-7, "lever_arm": 1.0},   # N/Hz^1/2, m
    "mosa_torque": {"enabled": True, "asd": 1.0e-9},                        # N m/Hz^1/2 per motor
    "dws": {"enabled": True, "asd": 10.0e-9, "magnification": 300.0},       # rad/Hz^1/2, 1
    "modulation": {
        "amplitude": 0.5e-9,                 # rad
        "frequency": 1.0,                    # Hz
        # deg; distinct, quadrature within a satellite (12/13, 23/21, 31/32)
        "phases": {"12": 0.0, "13": 90.0, "23": 120.0, "21": 210.0, "31": 240.0, "32": 330.0},
    },
}

_SUBSECTIONS = ("thruster", "mosa_torque", "dws", "modulation")


# ----------------------------------------------------------------------------- config
def merge_config(cfg: Mapping[str, Any] | None) -> dict:
    """Deep-merge ``cfg`` onto :data:`DEFAULTS` and check every value.

    Unknown keys and bad values raise ``ValueError`` naming ``closed_loop.<key>``.
    """
    out = copy.deepcopy(DEFAULTS)
    cfg = {} if cfg is None else cfg
    if not isinstance(cfg, Mapping):
        raise ValueError(f"cfg must be a mapping (the closed_loop config section), got {type(cfg).__name__}")
    for key, value in cfg.items():
        if key not in DEFAULTS:
            raise ValueError(f"closed_loop.{key}: unknown key; expected one of {sorted(DEFAULTS)}")
        if key in _SUBSECTIONS:
            if not isinstance(value, Mapping):
                raise ValueError(f"closed_loop.{key} must be a mapping")
            for sub, v in value.items():
                if sub not in DEFAULTS[key]:
                    raise ValueError(f"closed_loop.{key}.{sub}: unknown key; expected one of {sorted(DEFAULTS[key])}")
                if sub == "phases":
                    if not isinstance(v, Mapping):
                        raise ValueError("closed_loop.modulation.phases must map MOSA labels to degrees")
                    for m in v:
                        if str(m) not in labels.MOSAS:
                            raise ValueError(f"closed_loop.modulation.phases.{m}: unknown MOSA label")
                    out[key][sub].update({str(m): v[m] for m in v})
                else:
                    out[key][sub] = v
        else:
            out[key] = copy.deepcopy(value)
    _check_config(out)
    return out


def _positive(name: str, v: Any) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"closed_loop.{name} must be a number, got {v!r}") from None
    if not (math.isfinite(x) and x > 0):
        raise ValueError(f"closed_loop.{name} must be positive and finite, got {v!r}")
    return x


def _nonneg(name: str, v: Any) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"closed_loop.{name} must be a number, got {v!r}") from None
    if not (math.isfinite(x) and x >= 0):
        raise ValueError(f"closed_loop.{name} must be non-negative and finite, got {v!r}")
    return x


def _check_config(c: dict) -> None:
    _nonneg("transient", c["transient"])
    inertia = c["inertia_sc"]
    if not (isinstance(inertia, (list, tuple, np.ndarray)) and len(inertia) == 3):
        raise ValueError(f"closed_loop.inertia_sc must be three numbers (roll, pitch, yaw), got {inertia!r}")
    for k, v in zip(AXES, inertia):
        _positive(f"inertia_sc ({k})", v)
    _positive("inertia_mosa", c["inertia_mosa"])
    if float(inertia[2]) <= 2 * float(c["inertia_mosa"]):
        raise ValueError("closed_loop.inertia_sc (yaw) must exceed twice closed_loop.inertia_mosa "
                         "(the whole satellite includes both MOSAs)")
    for k in ("crossover_sc", "crossover_mosa", "integrator_ratio", "locked_opening_angle"):
        _positive(k, c[k])
    if _positive("lead_ratio", c["lead_ratio"]) <= 1:
        raise ValueError(f"closed_loop.lead_ratio must be > 1, got {c['lead_ratio']!r}")
    d = c["computation_delay"]
    if isinstance(d, bool) or not isinstance(d, (int, np.integer)) or d < 0:
        raise ValueError(f"closed_loop.computation_delay must be a non-negative integer (samples), got {d!r}")
    if c["attitude_determination"] not in ("nominal", "actual"):
        raise ValueError("closed_loop.attitude_determination must be 'nominal' or 'actual', "
                         f"got {c['attitude_determination']!r}")
    if not isinstance(c["breathing_feedforward"], bool):
        raise ValueError("closed_loop.breathing_feedforward must be a boolean")
    band = c["correlation_band"]
    if not (isinstance(band, (list, tuple)) and len(band) == 2 and 0 < float(band[0]) < float(band[1])):
        raise ValueError(f"closed_loop.correlation_band must be [f_low, f_high] with 0 < f_low < f_high, got {band!r}")
    for sec, key in (("thruster", "force_asd"), ("mosa_torque", "asd"), ("dws", "asd")):
        if not isinstance(c[sec]["enabled"], bool):
            raise ValueError(f"closed_loop.{sec}.enabled must be a boolean")
        _nonneg(f"{sec}.{key}", c[sec][key])
    _nonneg("thruster.lever_arm", c["thruster"]["lever_arm"])
    _positive("dws.magnification", c["dws"]["magnification"])
    _nonneg("modulation.amplitude", c["modulation"]["amplitude"])
    _positive("modulation.frequency", c["modulation"]["frequency"])
    for m, v in c["modulation"]["phases"].items():
        try:
            if not math.isfinite(float(v)):
                raise ValueError
        except (TypeError, ValueError):
            raise ValueError(f"closed_loop.modulation.phases.{m} must be a finite number (deg), got {v!r}") from None


def _check_mode(mode: Any) -> str:
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    return mode


def _check_fs(fs: Any) -> float:
    try:
        x = float(fs)
    except (TypeError, ValueError):
        raise ValueError(f"fs must be a positive number (Hz), got {fs!r}") from None
    if not (math.isfinite(x) and x > 0):
        raise ValueError(f"fs must be a positive number (Hz), got {fs!r}")
    return x


# ----------------------------------------------------------------------------- mechanics
def mass_matrices(mode: str, cfg: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Physical yaw mass matrix M (Φ, α1, α2), the mode's embedding E (3×2) and the inverse
    generalized mass of the four controlled degrees (roll, pitch, yaw, μ), 4×4."""
    _check_mode(mode)
    jx, jy, jz = (float(v) for v in cfg["inertia_sc"])
    jm = float(cfg["inertia_mosa"])
    m_phys = np.array([[jz, jm, jm], [jm, jm, 0.0], [jm, 0.0, jm]])
    if mode == "single":
        e = np.array([[-1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    else:
        e = np.array([[-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    m_yaw = e.T @ m_phys @ e
    minv = np.zeros((4, 4))
    minv[0, 0] = 1.0 / jx
    minv[1, 1] = 1.0 / jy
    minv[2:, 2:] = np.linalg.inv(m_yaw)
    return m_phys, e, minv


def effective_inertias(mode: str, cfg: Mapping[str, Any]) -> np.ndarray:
    """Inertia seen by each channel's actuator alone: 1 / (generalized inverse mass)_kk."""
    return 1.0 / np.diag(mass_matrices(mode, cfg)[2])


def dws_matrix(mode: str, psi1: float, psi2: float) -> np.ndarray:
    """``eq:jitter2DWS`` restricted by the mode: (η1, φ1, η2, φ2) = G · (θ_S, η_S, φ_S, μ)."""
    _check_mode(mode)
    k2 = 0.0 if mode == "single" else 1.0  # φ2 = φ_S − Δψ2, Δψ2 = 0 (single) or −q (symmetric)
    return np.array([
        [-math.sin(psi1), math.cos(psi1), 0.0, 0.0],
        [0.0, 0.0, 1.0, -1.0],
        [-math.sin(psi2), math.cos(psi2), 0.0, 0.0],
        [0.0, 0.0, 1.0, k2],
    ])


def attitude_matrix(mode: str, psi1: float = math.pi / 6, psi2: float = -math.pi / 6) -> np.ndarray:
    """Attitude determination (θ_S, η_S, φ_S, μ) = T · (η̂1, φ̂1, η̂2, φ̂2): the inverse of
    :func:`dws_matrix`. At psi = ±30° it is ``eq:singleTransform`` / ``eq:symTransform``."""
    return np.linalg.inv(dws_matrix(mode, psi1, psi2))


# ----------------------------------------------------------------------------- controllers
def controller_gain(inertia: float, crossover_hz: float, lead_ratio: float) -> float:
    """K = I ωc² / √a (N m/rad): unit loop gain of K·lead/(I s²) at ωc."""
    wc = 2 * math.pi * crossover_hz
    return inertia * wc**2 / math.sqrt(lead_ratio)


def controller_tf(inertia: float, crossover_hz: float, lead_ratio: float,
                  integrator_ratio: float) -> ct.TransferFunction:
    """C(s) = I ωc²/√a · (1 + √a s/ωc)/(1 + s/(√a ωc)) · (1 + ωi/s), ωi = ωc/integrator_ratio."""
    wc = 2 * math.pi * crossover_hz
    ra = math.sqrt(lead_ratio)
    wi = wc / integrator_ratio
    k = controller_gain(inertia, crossover_hz, lead_ratio)
    num = k * np.polymul([ra / wc, 1.0], [1.0, wi])
    den = np.polymul([1.0 / (ra * wc), 1.0], [1.0, 0.0])
    return ct.tf(num, den)


def _crossovers(cfg: Mapping[str, Any]) -> np.ndarray:
    fc_s, fc_m = float(cfg["crossover_sc"]), float(cfg["crossover_mosa"])
    return np.array([fc_s, fc_s, fc_s, fc_m])


def build_plant(mode: str, cfg: Mapping[str, Any], fs: float) -> ct.StateSpace:
    """Discrete (ZOH) plant: generalized forces f[0..3] → angles pos[0..3] = (θ_S, η_S, φ_S, μ).
    State: the four angles then their rates."""
    minv = mass_matrices(mode, cfg)[2]
    a = np.zeros((8, 8))
    a[:4, 4:] = np.eye(4)
    b = np.zeros((8, 4))
    b[4:, :] = minv
    c = np.hstack([np.eye(4), np.zeros((4, 4))])
    pc = ct.ss(a, b, c, np.zeros((4, 4)))
    pd = ct.c2d(pc, 1.0 / fs, method="zoh")
    return ct.ss(pd.A, pd.B, pd.C, pd.D, 1.0 / fs, inputs=[f"f[{i}]" for i in range(4)],
                 outputs=[f"pos[{i}]" for i in range(4)], name="plant")


def build_controllers(mode: str, cfg: Mapping[str, Any], fs: float) -> ct.StateSpace:
    """Block-diagonal discrete controllers (Tustin): est[0..3] → ucmd[0..3] = −C_k(z) est_k."""
    inertia = effective_inertias(mode, cfg)
    fc = _crossovers(cfg)
    blocks = []
    for k in range(4):
        ck = ct.ss(controller_tf(inertia[k], fc[k], float(cfg["lead_ratio"]), float(cfg["integrator_ratio"])))
        blocks.append(ct.c2d(ck, 1.0 / fs, method="tustin"))
    n = [b.nstates for b in blocks]
    a = np.zeros((sum(n), sum(n)))
    b = np.zeros((sum(n), 4))
    c = np.zeros((4, sum(n)))
    d = np.zeros((4, 4))
    o = 0
    for k, blk in enumerate(blocks):
        s = slice(o, o + n[k])
        a[s, s] = blk.A
        b[s, k] = blk.B[:, 0]
        c[k, s] = -blk.C[0, :]
        d[k, k] = -blk.D[0, 0]
        o += n[k]
    return ct.ss(a, b, c, d, 1.0 / fs, inputs=[f"est[{i}]" for i in range(4)],
                 outputs=[f"ucmd[{i}]" for i in range(4)], name="controller")


def _delay(n: int, fs: float) -> ct.StateSpace:
    """z^-n on four channels: ucmd → ua."""
    dt = 1.0 / fs
    names = dict(inputs=[f"ucmd[{i}]" for i in range(4)], outputs=[f"ua[{i}]" for i in range(4)], name="delay")
    if n == 0:
        return ct.ss(np.zeros((0, 0)), np.zeros((0, 4)), np.zeros((4, 0)), np.eye(4), dt, **names)
    ns = 4 * n
    a = np.zeros((ns, ns))
    b = np.zeros((ns, 4))
    c = np.zeros((4, ns))
    for k in range(4):
        base = k * n
        b[base, k] = 1.0
        for j in range(1, n):
            a[base + j, base + j - 1] = 1.0
        c[k, base + n - 1] = 1.0
    return ct.ss(a, b, c, np.zeros((4, 4)), dt, **names)


def _static(d: np.ndarray, inputs: list[str], outputs: list[str], name: str, fs: float) -> ct.StateSpace:
    ni, no = d.shape[1], d.shape[0]
    return ct.ss(np.zeros((0, 0)), np.zeros((0, ni)), np.zeros((no, 0)), d, 1.0 / fs,
                 inputs=inputs, outputs=outputs, name=name)


def _vec(name: str, n: int = 4) -> list[str]:
    return [f"{name}[{i}]" for i in range(n)]


def closed_loop(mode: str, cfg: Mapping[str, Any] | None, fs: float,
                psi1: float = math.pi / 6, psi2: float = -math.pi / 6,
                t_ad: np.ndarray | None = None) -> ct.StateSpace:
    """LTI closed loop of one satellite at frozen opening angles (python-control interconnect).

    Inputs: ``w[0..3]`` generalized disturbance forces (roll, pitch, yaw, μ; N m) and
    ``nd[0..3]`` DWS sensing noise (η1, φ1, η2, φ2; rad). Outputs: ``pos[0..3]`` (θ_S, η_S,
    φ_S, μ), ``dws[0..3]`` true DWS angles, ``meas[0..3]`` measured, ``ua[0..3]`` applied
    control forces.
    """
    cfg = merge_config(cfg)
    fs = _check_fs(fs)
    plant = build_plant(mode, cfg, fs)
    g = dws_matrix(mode, psi1, psi2)
    if t_ad is None:
        t_ad = attitude_matrix(mode) if cfg["attitude_determination"] == "nominal" else np.linalg.inv(g)
    sensor = _static(np.block([[g, np.zeros((4, 4))], [g, np.eye(4)]]), _vec("pos") + _vec("nd"),
                     _vec("dws") + _vec("meas"), "sensor", fs)
    ad = _static(np.asarray(t_ad, float), _vec("meas"), _vec("est"), "attitude", fs)
    ctrl = build_controllers(mode, cfg, fs)
    delay = _delay(int(cfg["computation_delay"]), fs)
    summ = ct.summing_junction(inputs=["ua", "w"], output="f", dimension=4, name="sum", dt=1.0 / fs)
    return ct.interconnect([plant, sensor, ad, ctrl, delay, summ],
                           inplist=_vec("w") + _vec("nd"), inputs=_vec("w") + _vec("nd"),
                           outlist=_vec("pos") + _vec("dws") + _vec("meas") + _vec("ua"),
                           outputs=_vec("pos") + _vec("dws") + _vec("meas") + _vec("ua"),
                           name="closed_loop")


def _open_loop(mode: str, cfg: dict, fs: float, psi1: float, psi2: float) -> ct.StateSpace:
    """MIMO return path at the plant input: ua (injected) → ucmd delayed (4×4)."""
    plant = build_plant(mode, cfg, fs)
    g = dws_matrix(mode, psi1, psi2)
    t_ad = attitude_matrix(mode) if cfg["attitude_determination"] == "nominal" else np.linalg.inv(g)
    sensor = _static(g, _vec("pos"), _vec("meas"), "sensor", fs)
    ad = _static(np.asarray(t_ad, float), _vec("meas"), _vec("est"), "attitude", fs)
    ctrl = build_controllers(mode, cfg, fs)
    delay = _delay(int(cfg["computation_delay"]), fs)
    delay = ct.ss(delay.A, delay.B, delay.C, delay.D, 1.0 / fs, inputs=_vec("ucmd"),
                  outputs=_vec("r"), name="delay")
    return ct.interconnect([plant, sensor, ad, ctrl, delay], inplist=_vec("f"), inputs=_vec("f"),
                           outlist=_vec("r"), outputs=_vec("r"), name="open_loop")


def loop_transfer(mode: str, cfg: Mapping[str, Any] | None, fs: float, loop: str,
                  psi1: float = math.pi / 6, psi2: float = -math.pi / 6) -> ct.StateSpace:
    """Loop-at-a-time transfer L_k(z) of ``loop`` broken at its actuator, all other loops
    closed; the closed loop of that channel is 1/(1 + L_k)."""
    cfg = merge_config(cfg)
    fs = _check_fs(fs)
    if loop not in LOOPS:
        raise ValueError(f"loop must be one of {LOOPS}, got {loop!r}")
    k = LOOPS.index(loop)
    ol = _open_loop(mode, cfg, fs, psi1, psi2)
    a, b, c, d = ol.A, ol.B, ol.C, ol.D
    rest = [i for i in range(4) if i != k]
    # close the other loops: u_r = r_r (the controller output already carries the minus sign)
    m = np.linalg.inv(np.eye(3) - d[np.ix_(rest, rest)])
    a2 = a + b[:, rest] @ m @ c[rest, :]
    b2 = b[:, [k]] + b[:, rest] @ m @ d[np.ix_(rest, [k])]
    c2 = c[[k], :] + d[np.ix_([k], rest)] @ m @ c[rest, :]
    d2 = d[np.ix_([k], [k])] + d[np.ix_([k], rest)] @ m @ d[np.ix_(rest, [k])]
    return ct.ss(a2, -b2, c2, -d2, 1.0 / fs)  # L = −(r_k / u_k)


def frequency_response(sys: ct.StateSpace, f: np.ndarray) -> np.ndarray:
    """H(e^{2πi f/fs}) of a discrete state-space system, shape (outputs, inputs, len(f))."""
    z = np.exp(2j * np.pi * np.asarray(f, float) * sys.dt)
    a, b, c, d = sys.A, sys.B, sys.C, sys.D
    eye = np.eye(a.shape[0])
    h = np.empty((c.shape[0], b.shape[1], z.size), complex)
    for i, zi in enumerate(z):
        h[:, :, i] = c @ np.linalg.solve(zi * eye - a, b) + d
    return h


def _margins_siso(sys: ct.StateSpace, fmin: float = 1e-7) -> dict[str, float]:
    """Phase and gain margins of a discrete SISO loop from its frequency response.

    Crossings are bracketed on a dense log grid and refined by bisection on the exact
    response. Returns the lowest phase margin over all gain crossovers, the upper gain
    margin (smallest gain increase to instability) and the lower gain margin (largest gain
    reduction, < 0 dB) of the phase crossovers.
    """
    fny = 0.5 / sys.dt
    f = np.logspace(np.log10(fmin), np.log10(fny * (1 - 1e-9)), 6000)

    def resp(x):
        return frequency_response(sys, np.atleast_1d(x))[0, 0]

    h = resp(f)
    mag = np.log(np.abs(h))
    ph = np.unwrap(np.angle(h))

    def bisect(g, lo, hi):
        glo = g(lo)
        for _ in range(60):
            mid = np.sqrt(lo * hi)
            gm = g(mid)
            if np.sign(gm) == np.sign(glo):
                lo, glo = mid, gm
            else:
                hi = mid
        return np.sqrt(lo * hi)

    pms, wgcs = [], []
    for i in np.nonzero(np.sign(mag[:-1]) != np.sign(mag[1:]))[0]:
        fc = bisect(lambda x: np.log(np.abs(resp(x)[0])), f[i], f[i + 1])
        pm = (np.degrees(np.angle(resp(fc)[0])) + 180.0 + 180.0) % 360.0 - 180.0
        pms.append(pm)
        wgcs.append(fc)
    gms, fpcs = [], []
    kk = np.floor((ph + np.pi) / (2 * np.pi))  # phase = -pi + 2 pi k crossings
    for i in np.nonzero(kk[:-1] != kk[1:])[0]:
        target = -np.pi + 2 * np.pi * max(kk[i], kk[i + 1])
        p0 = ph[i]

        def g(x, target=target, p0=p0):
            # continuous phase near f[i]: unwrap relative to p0
            a = np.angle(resp(x)[0])
            a = a + 2 * np.pi * np.round((p0 - a) / (2 * np.pi))
            return a - target

        fp = bisect(g, f[i], f[i + 1])
        gms.append(1.0 / np.abs(resp(fp)[0]))
        fpcs.append(fp)
    gms, fpcs = np.asarray(gms), np.asarray(fpcs)
    out = {"crossover_hz": float("nan"), "phase_margin_deg": float("nan"),
           "gain_margin_db": float("inf"), "phase_crossover_hz": float("nan"),
           "lower_gain_margin_db": float("-inf")}
    if pms:
        i = int(np.argmin(pms))
        out["crossover_hz"], out["phase_margin_deg"] = float(wgcs[i]), float(pms[i])
    up = gms > 1
    if np.any(up):
        i = int(np.argmin(np.where(up, gms, np.inf)))
        out["gain_margin_db"], out["phase_crossover_hz"] = float(20 * np.log10(gms[i])), float(fpcs[i])
    lo = gms < 1
    if np.any(lo):
        out["lower_gain_margin_db"] = float(20 * np.log10(gms[lo].max()))
    return out


def loop_margins(mode: str, cfg: Mapping[str, Any] | None, fs: float,
                 psi1: float = math.pi / 6, psi2: float = -math.pi / 6) -> dict[str, dict[str, float]]:
    """Gain, crossover, phase and gain margins of every loop (loop at a time).

    ``gain_margin_db`` is the upper margin (gain increase to instability, from the delay and
    the lead pole); ``lower_gain_margin_db`` the gain reduction to instability of these
    conditionally stable (double integrator + integrator) loops, as a negative dB number.
    """
    cfg = merge_config(cfg)
    fs = _check_fs(fs)
    key = (mode, fs, json.dumps(cfg, sort_keys=True), float(psi1), float(psi2))
    return copy.deepcopy(_loop_margins_cached(key))


@functools.lru_cache(maxsize=32)
def _loop_margins_cached(key: tuple) -> dict[str, dict[str, float]]:
    mode, fs, cfg_json, psi1, psi2 = key
    cfg = json.loads(cfg_json)
    inertia = effective_inertias(mode, cfg)
    fc = _crossovers(cfg)
    out = {}
    for k, loop in enumerate(LOOPS):
        lk = loop_transfer(mode, cfg, fs, loop, psi1, psi2)
        out[loop] = {
            "gain": controller_gain(inertia[k], fc[k], float(cfg["lead_ratio"])),
            "inertia": float(inertia[k]),
            "crossover_design_hz": float(fc[k]),
            **_margins_siso(lk),
        }
    return out


def spectral_radius(mode: str, cfg: Mapping[str, Any] | None, fs: float,
                    psi1: float = math.pi / 6, psi2: float = -math.pi / 6) -> float:
    """max |eig| of the discrete closed loop (< 1: stable)."""
    return float(np.max(np.abs(np.linalg.eigvals(closed_loop(mode, cfg, fs, psi1, psi2).A))))


# ----------------------------------------------------------------------------- noise levels
def input_asds(mode: str, cfg: Mapping[str, Any]) -> np.ndarray:
    """One-sided ASDs of the eight white inputs (w[0..3] in N m/Hz^1/2, nd[0..3] in rad/Hz^1/2)."""
    _check_mode(mode)
    th = cfg["thruster"]
    t_asd = float(th["force_asd"]) * float(th["lever_arm"]) if th["enabled"] else 0.0
    m_asd = float(cfg["mosa_torque"]["asd"]) if cfg["mosa_torque"]["enabled"] else 0.0
    m_asd *= 1.0 if mode == "single" else math.sqrt(2.0)  # q is driven by n1 − n2
    d = cfg["dws"]
    d_asd = float(d["asd"]) / float(d["magnification"]) if d["enabled"] else 0.0
    return np.array([t_asd, t_asd, t_asd, m_asd, d_asd, d_asd, d_asd, d_asd])


#: per-satellite output names of :func:`predicted_asd` (left = MOSA 1, right = MOSA 2)
LOCAL_OUTPUTS: tuple[str, ...] = (
    "sc_roll", "sc_pitch", "sc_yaw", "mosa_yaw_left", "mosa_yaw_right",
    "dws_eta_left", "dws_phi_left", "dws_eta_right", "dws_phi_right",
    "dws_eta_measured_left", "dws_phi_measured_left", "dws_eta_measured_right", "dws_phi_measured_right",
    "torque_roll", "torque_pitch", "torque_yaw", "torque_mosa",
)
# torque_* are the applied feedback forces of the four channels (torque_mosa: the generalized
# force on μ; per motor it is the same in single mode and ±1/2 of it in symmetric mode).


def _output_selector(mode: str) -> np.ndarray:
    """Rows mapping the closed-loop outputs (pos, dws, meas, ua) to :data:`LOCAL_OUTPUTS`."""
    k2 = 0.0 if mode == "single" else -1.0
    s = np.zeros((len(LOCAL_OUTPUTS), 16))
    s[0, 0] = s[1, 1] = s[2, 2] = 1.0
    s[3, 3] = 1.0
    s[4, 3] = k2
    for i in range(4):
        s[5 + i, 4 + i] = 1.0
        s[9 + i, 8 + i] = 1.0
        s[13 + i, 12 + i] = 1.0
    return s


def predicted_asd(f: np.ndarray, mode: str, cfg: Mapping[str, Any] | None, fs: float,
                  psi1: float = math.pi / 6, psi2: float = -math.pi / 6,
                  sources: tuple[str, ...] = ("thruster", "mosa_torque", "dws")) -> dict[str, np.ndarray]:
    """Analytic one-sided ASDs of :data:`LOCAL_OUTPUTS` at ``f`` (Hz): the discrete
    closed-loop transfer functions times the white input ASDs, summed in power over the
    independent inputs. ``sources`` selects which noise sources contribute."""
    cfg = merge_config(cfg)
    fs = _check_fs(fs)
    for s in sources:
        if s not in ("thruster", "mosa_torque", "dws"):
            raise ValueError(f"sources: unknown noise source {s!r}")
    sys = closed_loop(mode, cfg, fs, psi1, psi2)
    asd_in = input_asds(mode, cfg)
    keep = np.zeros(8, bool)
    keep[:3] = "thruster" in sources
    keep[3] = "mosa_torque" in sources
    keep[4:] = "dws" in sources
    asd_in = np.where(keep, asd_in, 0.0)
    sel = _output_selector(mode)
    h = np.einsum("oj,jif->oif", sel, frequency_response(sys, f))
    power = np.einsum("oif,i->of", np.abs(h) ** 2, asd_in**2)
    return {name: np.sqrt(power[j]) for j, name in enumerate(LOCAL_OUTPUTS)}


# ----------------------------------------------------------------------------- simulator
@njit(cache=True)
def _kernel(ad, bd, ac, bc, cc, dc, delay, w, nd, coef, tr, ty, gy, pos_out, u_out):  # pragma: no cover - numba
    """Discrete closed loop of one satellite with time-varying DWS kinematics.

    coef (4, N): cos ψ1, sin ψ1, cos ψ2, sin ψ2 per sample; tr (4, Nt), Nt ∈ {1, N}:
    roll/pitch rows of the attitude determination on (η̂1, η̂2); ty (4,): yaw/μ rows on
    (φ̂1, φ̂2); gy (2,): μ coefficient of φ1, φ2.
    """
    nx = ad.shape[0]
    nc = ac.shape[0]
    n = w.shape[1]
    x = np.zeros(nx)
    xn = np.zeros(nx)
    xc = np.zeros(nc)
    xcn = np.zeros(nc)
    est = np.zeros(4)
    v = np.zeros(4)
    f = np.zeros(4)
    buf = np.zeros((max(delay, 1), 4))
    head = 0
    tv = tr.shape[1] > 1
    for t in range(n):
        th = x[0]
        et = x[1]
        ph = x[2]
        mu = x[3]
        e1 = -coef[1, t] * th + coef[0, t] * et + nd[0, t]
        p1 = ph + gy[0] * mu + nd[1, t]
        e2 = -coef[3, t] * th + coef[2, t] * et + nd[2, t]
        p2 = ph + gy[1] * mu + nd[3, t]
        j = t if tv else 0
        est[0] = tr[0, j] * e1 + tr[1, j] * e2
        est[1] = tr[2, j] * e1 + tr[3, j] * e2
        est[2] = ty[0] * p1 + ty[1] * p2
        est[3] = ty[2] * p1 + ty[3] * p2
        for i in range(4):
            acc = 0.0
            for k in range(nc):
                acc += cc[i, k] * xc[k]
            for k in range(4):
                acc += dc[i, k] * est[k]
            v[i] = acc
        for i in range(nc):
            acc = 0.0
            for k in range(nc):
                acc += ac[i, k] * xc[k]
            for k in range(4):
                acc += bc[i, k] * est[k]
            xcn[i] = acc
        for i in range(nc):
            xc[i] = xcn[i]
        if delay == 0:
            for i in range(4):
                f[i] = v[i]
        else:
            for i in range(4):
                f[i] = buf[head, i]
                buf[head, i] = v[i]
            head = (head + 1) % delay
        for i in range(4):
            pos_out[i, t] = x[i]
            u_out[i, t] = f[i]
            f[i] += w[i, t]
        for i in range(nx):
            acc = 0.0
            for k in range(nx):
                acc += ad[i, k] * x[k]
            for k in range(4):
                acc += bd[i, k] * f[k]
            xn[i] = acc
        for i in range(nx):
            x[i] = xn[i]


def simulate_satellite(mode: str, cfg: Mapping[str, Any] | None, fs: float, w: np.ndarray,
                       nd: np.ndarray, psi1: np.ndarray | float, psi2: np.ndarray | float
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Run the closed loop of one satellite from rest.

    ``w`` (4, N) generalized disturbance forces (N m), ``nd`` (4, N) DWS sensing noise (rad),
    ``psi1``/``psi2`` the opening-angle set-points of MOSA 1 and 2 (scalars or (N,) arrays,
    rad). Returns ``pos`` (4, N) = (θ_S, η_S, φ_S, μ) and ``ua`` (4, N) the applied control
    forces; at constant psi identical (to rounding) with scipy ``dlsim`` of :func:`closed_loop`.
    """
    cfg = merge_config(cfg)
    fs = _check_fs(fs)
    w = np.ascontiguousarray(w, dtype=float)
    nd = np.ascontiguousarray(nd, dtype=float)
    n = w.shape[1]
    if w.shape != (4, n) or nd.shape != (4, n):
        raise ValueError(f"w and nd must both be (4, N); got {w.shape} and {nd.shape}")
    p1 = np.broadcast_to(np.asarray(psi1, float), (n,))
    p2 = np.broadcast_to(np.asarray(psi2, float), (n,))
    coef = np.ascontiguousarray(np.stack([np.cos(p1), np.sin(p1), np.cos(p2), np.sin(p2)]))
    if cfg["attitude_determination"] == "nominal":
        t0 = attitude_matrix(mode)
        tr = np.array([[t0[0, 0]], [t0[0, 2]], [t0[1, 0]], [t0[1, 2]]])
    else:  # exact inverse of [[-s1, c1], [-s2, c2]] per sample
        det = -coef[1] * coef[2] + coef[3] * coef[0]
        tr = np.ascontiguousarray(np.stack([coef[2] / det, -coef[0] / det, coef[3] / det, -coef[1] / det]))
    t0 = attitude_matrix(mode)
    ty = np.array([t0[2, 1], t0[2, 3], t0[3, 1], t0[3, 3]])
    gy = np.array([-1.0, 0.0 if mode == "single" else 1.0])
    plant = build_plant(mode, cfg, fs)
    ctrl = build_controllers(mode, cfg, fs)
    pos = np.empty((4, n))
    ua = np.empty((4, n))
    _kernel(np.ascontiguousarray(plant.A), np.ascontiguousarray(plant.B), np.ascontiguousarray(ctrl.A),
            np.ascontiguousarray(ctrl.B), np.ascontiguousarray(ctrl.C), np.ascontiguousarray(ctrl.D),
            int(cfg["computation_delay"]), w, nd, coef, tr, ty, gy, pos, ua)
    return pos, ua


# ----------------------------------------------------------------------------- set-points
def _second_derivative(x: np.ndarray, dt: float) -> np.ndarray:
    """Second time derivative of slowly varying samples (last axis), centred differences."""
    if x.shape[-1] < 3:
        return np.zeros_like(x)
    x = x - x[..., :1]
    return np.gradient(np.gradient(x, dt, axis=-1, edge_order=2), dt, axis=-1, edge_order=2)


def setpoints(mode: str, psi_left: np.ndarray, psi_right: np.ndarray, locked_angle: float
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Breathing-driven references of one satellite from the beam angles ``psi_left`` (+) and
    ``psi_right`` (−) given about the satellite x axis of the symmetric frame.

    Returns (Φ_ref, α1_ref, α2_ref): satellite yaw reference (physical sense) and the MOSA
    opening-angle set-points relative to the satellite. ``locked_angle`` (rad, > 0) is |α2|
    of the locked MOSA in single mode.
    """
    _check_mode(mode)
    if mode == "single":
        phi_ref = psi_right + locked_angle          # satellite turns so the locked MOSA points at its beam
        a2 = np.full_like(psi_right, -locked_angle)
    else:
        phi_ref = 0.5 * (psi_left + psi_right)      # satellite x on the bisector
        a2 = psi_right - phi_ref
    a1 = psi_left - phi_ref
    return phi_ref, a1, a2


def modulation_signal(cfg: Mapping[str, Any], t: np.ndarray) -> np.ndarray:
    """Six set-point modulations m (mosa, time) in rad, MOSA order of :data:`labels.MOSAS`."""
    mod = cfg["modulation"]
    amp, fm = float(mod["amplitude"]), float(mod["frequency"])
    ph = np.deg2rad([float(mod["phases"][m]) for m in labels.MOSAS])
    return amp * np.sin(2 * np.pi * fm * t[None, :] + ph[:, None])


def band_correlation(x: np.ndarray, y: np.ndarray, fs: float, band: tuple[float, float],
                     order: int = 4) -> float:
    """Correlation coefficient of ``x`` and ``y`` after a zero-phase Butterworth band-pass;
    5 periods of the lower band edge are discarded at each end."""
    lo, hi = float(band[0]), float(band[1])
    hi = min(hi, 0.45 * fs)
    sos = signal.butter(order, [lo, hi], btype="bandpass", fs=fs, output="sos")
    xf = signal.sosfiltfilt(sos, x)
    yf = signal.sosfiltfilt(sos, y)
    cut = int(round(5 * fs / lo))
    if xf.size > 4 * cut:
        xf, yf = xf[cut:-cut], yf[cut:-cut]
    xf, yf = xf - xf.mean(), yf - yf.mean()
    den = math.sqrt(float(np.dot(xf, xf)) * float(np.dot(yf, yf)))
    return float(np.dot(xf, yf) / den) if den > 0 else float("nan")


# ----------------------------------------------------------------------------- stage
def _check_psi(psi: Any, n: int) -> np.ndarray:
    dims = getattr(psi, "dims", None)
    if dims is not None and set(dims) == {"mosa", "time"}:  # an xarray DataArray from orbits.nc
        try:
            psi = psi.transpose("mosa", "time").sel(mosa=list(labels.MOSAS))
        except KeyError:
            raise ValueError(f"psi must have the mosa labels {labels.MOSAS}") from None
    try:
        arr = np.asarray(psi, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("psi must be a numeric array (mosa, time) in rad") from None
    if arr.shape != (len(labels.MOSAS), n):
        raise ValueError(f"psi must have shape (6, {n}) = (mosa, round(duration*fs)), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("psi contains NaN or inf")
    if np.any(np.abs(arr) >= np.pi / 2):
        raise ValueError("psi must be opening angles in rad with |psi| < pi/2 (about ±30°)")
    return arr


def _check_modulation(modulation: Any) -> bool:
    if isinstance(modulation, (bool, np.bool_)):
        return bool(modulation)
    if modulation in ("on", "off"):
        return modulation == "on"
    raise ValueError(f"modulation must be a bool (or 'on'/'off'), got {modulation!r}")


def _attrs(long_name: str, units: str) -> dict:
    return {"long_name": long_name, "units": units}


def simulate_jitter(psi: np.ndarray, fs: float, duration: float, mode: str, modulation: bool,
                    cfg: Mapping[str, Any] | None, seed: int, diagnostics: bool = True) -> xr.Dataset:
    """Closed-loop jitter of the three satellites (product ``results/jitter/{mode}_{modulation}.nc``).

    ``psi`` (mosa, time) are the beam opening angles from the orbit stage on the output time
    grid (``round(duration*fs)`` samples, rad; an array in :data:`labels.MOSAS` order or the
    ``psi`` DataArray of ``orbits.nc``). ``cfg`` is the ``closed_loop`` config section
    (missing keys from :data:`DEFAULTS`). A transient of ``cfg['transient']`` s is simulated
    before t = 0 (set-points extrapolated with the first breathing acceleration) and
    discarded. Same inputs ⇒ bit-identical output; the disturbance realisations do not depend
    on ``mode`` or ``modulation``. ``diagnostics=False`` skips the loop margins, spectral radius
    and DWS correlation attributes (for auxiliary simulations that only need the series).
    """
    mode = _check_mode(mode)
    fs = _check_fs(fs)
    try:
        duration = float(duration)
    except (TypeError, ValueError):
        raise ValueError(f"duration must be a positive number (s), got {duration!r}") from None
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a positive number (s), got {duration!r}")
    modulation = _check_modulation(modulation)
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    cfg = merge_config(cfg)
    n = int(round(duration * fs))
    if n < 16:
        raise ValueError(f"duration*fs must give at least 16 samples, got {n}")
    psi = _check_psi(psi, n)
    dt = 1.0 / fs
    n_tr = int(round(float(cfg["transient"]) * fs))
    ntot = n_tr + n
    t_all = (np.arange(ntot) - n_tr) * dt
    t_out = np.arange(n) / fs  # identical to tqpipe.orbits.time_grid

    m_phys, emb, _ = mass_matrices(mode, cfg)
    jm = float(cfg["inertia_mosa"])
    locked = math.radians(float(cfg["locked_opening_angle"]))
    th, mt, dw = cfg["thruster"], cfg["mosa_torque"], cfg["dws"]
    std_thr = float(th["force_asd"]) * float(th["lever_arm"]) * math.sqrt(fs / 2) if th["enabled"] else 0.0
    std_mot = float(mt["asd"]) * math.sqrt(fs / 2) if mt["enabled"] else 0.0
    std_dws = float(dw["asd"]) / float(dw["magnification"]) * math.sqrt(fs / 2) if dw["enabled"] else 0.0
    mod_all = modulation_signal(cfg, t_all) if modulation else np.zeros((6, ntot))
    wmod2 = (2 * np.pi * float(cfg["modulation"]["frequency"])) ** 2
    ff = bool(cfg["breathing_feedforward"])

    def draw(std: float, *name: object) -> np.ndarray:
        x = stream_rng(seed, "closedloop", *name).standard_normal(ntot)
        return x * std

    out = {k: np.empty((3, n)) for k in ("roll", "pitch", "yaw")}
    mosa = {k: np.empty((6, n)) for k in ("yaw", "eta", "phi", "eta_m", "phi_m", "eta_r", "phi_r", "torque",
                                          "setpoint")}
    trq = {k: np.empty((3, n)) for k in ("roll", "pitch", "yaw")}
    stroke = np.zeros(6)
    jit_rms = np.zeros(6)
    corr = np.zeros(3)
    radius = 0.0
    for s_i, sc in enumerate(labels.SPACECRAFT):
        left, right = labels.left_mosa(sc), labels.right_mosa(sc)
        il, ir = labels.MOSAS.index(left), labels.MOSAS.index(right)
        phi_ref, a1, a2 = setpoints(mode, psi[il], psi[ir], locked)
        qref = np.stack([phi_ref, a1, a2])
        qacc = _second_derivative(qref, dt)
        # reference forces on (φ_S, μ): −Eᵀ M Q_ref'' (breathing), extended over the transient
        r_b = -emb.T @ m_phys @ qacc
        r_b = np.concatenate([np.repeat(r_b[:, :1], n_tr, axis=1), r_b], axis=1)
        m1, m2 = mod_all[il], mod_all[ir]
        macc = np.stack([np.zeros(ntot), -wmod2 * m1, -wmod2 * m2])
        r_m = -emb.T @ m_phys @ macc
        ff_b = -r_b if ff else np.zeros_like(r_b)
        ff_m = np.stack([np.zeros(ntot), -r_m[1]])  # the MOSA coordinate feeds the modulation forward
        w = np.zeros((4, ntot))
        for k, ax in enumerate(AXES):
            w[k] = draw(std_thr, "thruster", sc, ax)
        n_left = draw(std_mot, "mosa_torque", left)
        n_right = draw(std_mot, "mosa_torque", right)
        w[3] = n_left if mode == "single" else n_left - n_right
        w[2:] += r_b + ff_b + r_m + ff_m
        nd = np.stack([draw(std_dws, "dws", left, "eta"), draw(std_dws, "dws", left, "phi"),
                       draw(std_dws, "dws", right, "eta"), draw(std_dws, "dws", right, "phi")])
        p1 = np.concatenate([np.full(n_tr, a1[0]), a1])
        p2 = np.concatenate([np.full(n_tr, a2[0]), a2])
        pos, ua = simulate_satellite(mode, cfg, fs, w, nd, p1, p2)
        keep = slice(n_tr, None)
        pos, ua, nd = pos[:, keep], ua[:, keep], nd[:, keep]
        m1, m2 = m1[keep], m2[keep]
        mu = pos[3]
        y1 = mu + m1
        y2 = (np.zeros(n) if mode == "single" else -mu) + m2
        out["roll"][s_i], out["pitch"][s_i], out["yaw"][s_i] = pos[0], pos[1], pos[2]
        c1, s1, c2, s2 = np.cos(a1), np.sin(a1), np.cos(a2), np.sin(a2)
        eta1 = c1 * pos[1] - s1 * pos[0]
        eta2 = c2 * pos[1] - s2 * pos[0]
        phi1 = pos[2] - y1
        phi2 = pos[2] - y2
        for idx, yv, ev, pv, ne, npv, sp in ((il, y1, eta1, phi1, nd[0], nd[1], a1),
                                             (ir, y2, eta2, phi2, nd[2], nd[3], a2)):
            mosa["yaw"][idx] = yv
            mosa["eta"][idx] = ev
            mosa["phi"][idx] = pv
            mosa["eta_m"][idx] = ev + ne
            mosa["phi_m"][idx] = pv + npv
            # redundant quadrant photodiode: same angles, own sensing noise, not in the loop
            mosa["eta_r"][idx] = ev + draw(std_dws, "dws_redundant", labels.MOSAS[idx], "eta")[keep]
            mosa["phi_r"][idx] = pv + draw(std_dws, "dws_redundant", labels.MOSAS[idx], "phi")[keep]
            mosa["setpoint"][idx] = sp
        trq["roll"][s_i], trq["pitch"][s_i] = ua[0], ua[1]
        trq["yaw"][s_i] = ua[2] + (ff_b[0] + ff_m[0])[keep]
        u_mu = ua[3] + (ff_b[1] + ff_m[1])[keep]
        if mode == "single":
            mosa["torque"][il], mosa["torque"][ir] = u_mu, np.zeros(n)
        else:
            mosa["torque"][il], mosa["torque"][ir] = 0.5 * u_mu, -0.5 * u_mu
        dyn1 = y1 - m1
        dyn2 = y2 - m2
        stroke[il] = np.ptp(a1 + y1)
        stroke[ir] = np.ptp(a2 + y2)
        jit_rms[il] = np.sqrt(np.mean((dyn1 - dyn1.mean()) ** 2))
        jit_rms[ir] = np.sqrt(np.mean((dyn2 - dyn2.mean()) ** 2))
        corr[s_i] = band_correlation(mosa["phi_m"][il], mosa["phi_m"][ir], fs, cfg["correlation_band"]) \
            if diagnostics and n > 8 * fs / float(cfg["correlation_band"][0]) else float("nan")
        for j in ((0, -1) if diagnostics else ()):
            radius = max(radius, spectral_radius(mode, cfg, fs, float(a1[j]), float(a2[j])))

    margins = loop_margins(mode, cfg, fs) if diagnostics else {}
    if not diagnostics:
        radius = float("nan")
    actuated = [labels.MOSAS.index(labels.left_mosa(s)) for s in labels.SPACECRAFT]
    if mode == "symmetric":
        actuated += [labels.MOSAS.index(labels.right_mosa(s)) for s in labels.SPACECRAFT]
    attrs: dict[str, Any] = {
        "mode": mode,
        "modulation": "on" if modulation else "off",
        "fs": fs,
        "seed": int(seed),
        "transient_discarded": float(n_tr * dt),
        "thruster_torque_asd": float(input_asds(mode, cfg)[0]),
        "mosa_torque_asd": float(cfg["mosa_torque"]["asd"]) if cfg["mosa_torque"]["enabled"] else 0.0,
        "dws_sensing_asd": float(input_asds(mode, cfg)[4]),
        "closed_loop_spectral_radius": radius,
        "mosa_stroke": float(stroke.max()),
        "mosa_jitter_rms": float(np.sqrt(np.mean(jit_rms[actuated] ** 2))),
        "dws_phi_measured_band_correlation": corr,
        "correlation_band": np.asarray(cfg["correlation_band"], float),
    }
    for loop, mg in margins.items():
        for key, val in mg.items():
            attrs[f"{loop}_loop_{key}"] = val
    if modulation:
        attrs["modulation_amplitude"] = float(cfg["modulation"]["amplitude"])
        attrs["modulation_frequency"] = float(cfg["modulation"]["frequency"])
        attrs["modulation_phases_deg"] = np.array([float(cfg["modulation"]["phases"][m]) for m in labels.MOSAS])

    # netCDF products carry no NaN/inf: undefined numbers (e.g. a correlation of silent series,
    # a gain margin without phase crossing) are left out and listed instead
    undefined = [k for k, v in attrs.items()
                 if isinstance(v, (float, np.ndarray)) and not np.all(np.isfinite(v))]
    for k in undefined:
        del attrs[k]
    attrs["undefined_attributes"] = " ".join(undefined)

    sc_dims, mosa_dims = ("sc", "time"), ("mosa", "time")
    data_vars = {
        "sc_roll": (sc_dims, out["roll"], _attrs("satellite roll jitter theta_S (S relative to S*)", "rad")),
        "sc_pitch": (sc_dims, out["pitch"], _attrs("satellite pitch jitter eta_S (S relative to S*)", "rad")),
        "sc_yaw": (sc_dims, out["yaw"], _attrs("satellite yaw jitter phi_S (S relative to S*, paper sign)", "rad")),
        "mosa_yaw": (mosa_dims, mosa["yaw"], _attrs("MOSA yaw jitter Delta psi relative to its opening-angle set-point (incl. modulation)", "rad")),
        "dws_eta": (mosa_dims, mosa["eta"], _attrs("true DWS pitch eta^DWS (eq:jitter2DWS)", "rad")),
        "dws_phi": (mosa_dims, mosa["phi"], _attrs("true DWS yaw phi^DWS (eq:jitter2DWS)", "rad")),
        "dws_eta_measured": (mosa_dims, mosa["eta_m"], _attrs("measured DWS pitch (true + sensing noise)", "rad")),
        "dws_phi_measured": (mosa_dims, mosa["phi_m"], _attrs("measured DWS yaw (true + sensing noise)", "rad")),
        "dws_eta_redundant": (mosa_dims, mosa["eta_r"], _attrs("DWS pitch from the redundant photodiode (true + independent sensing noise; not used by the loop)", "rad")),
        "dws_phi_redundant": (mosa_dims, mosa["phi_r"], _attrs("DWS yaw from the redundant photodiode (true + independent sensing noise; not used by the loop)", "rad")),
        "torque_sc_roll": (sc_dims, trq["roll"], _attrs("satellite roll control torque", "N m")),
        "torque_sc_pitch": (sc_dims, trq["pitch"], _attrs("satellite pitch control torque", "N m")),
        "torque_sc_yaw": (sc_dims, trq["yaw"], _attrs("satellite yaw control torque (paper sign, incl. feed-forward)", "N m")),
        "torque_mosa": (mosa_dims, mosa["torque"], _attrs("MOSA motor control torque (incl. feed-forward)", "N m")),
        "mosa_setpoint": (mosa_dims, mosa["setpoint"], _attrs("MOSA opening-angle set-point relative to the satellite x axis", "rad")),
        "mosa_stroke": (("mosa",), stroke, _attrs("peak-to-peak MOSA angle (set-point + jitter) over the span", "rad")),
        "mosa_jitter_rms": (("mosa",), jit_rms, _attrs("rms of the MOSA feedback jitter (modulation excluded, mean removed)", "rad")),
    }
    coords = {
        "time": ("time", t_out, _attrs("time since the end of the discarded transient", "s")),
        "sc": ("sc", list(labels.SPACECRAFT), _attrs("spacecraft label", "1")),
        "mosa": ("mosa", list(labels.MOSAS), _attrs("MOSA ij on spacecraft i pointing to j", "1")),
    }
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)
