"""Feedback control of one satellite: controllers, plant, closed loop, margins, predicted ASDs."""

from __future__ import annotations

import copy
import functools
import json
import logging
import math
from collections.abc import Mapping
from typing import Any

import control as ct
import numpy as np

from ._checks import LOOPS, check_fs, check_mode, check_section
from .mechanics import attitude_matrix, dws_matrix, effective_inertias, mass_matrices
from .readout import sensing_asd

log = logging.getLogger(__name__)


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


def _measured(g: np.ndarray, response: np.ndarray | None) -> np.ndarray:
    """pos → measured DWS angles: the kinematics ``g``, then the readout's linear response."""
    return g if response is None else np.asarray(response, float) @ g


def closed_loop(mode: str, cfg: Mapping[str, Any], fs: float,
                psi1: float = math.pi / 6, psi2: float = -math.pi / 6,
                t_ad: np.ndarray | None = None, response: np.ndarray | None = None) -> ct.StateSpace:
    """LTI closed loop of one satellite at frozen opening angles (python-control interconnect).

    Inputs: ``w[0..3]`` generalized disturbance forces (roll, pitch, yaw, μ; N m) and
    ``nd[0..3]`` DWS sensing noise (η1, φ1, η2, φ2; rad). Outputs: ``pos[0..3]`` (θ_S, η_S,
    φ_S, μ), ``dws[0..3]`` true DWS angles, ``meas[0..3]`` measured, ``ua[0..3]`` applied
    control forces. ``response`` (4×4 on η1, φ1, η2, φ2; None = identity) is the linear part
    of the primary readout's gain error and cross-talk (:func:`.readout.response_matrix`).
    """
    cfg = check_section(cfg)
    fs = check_fs(fs)
    plant = build_plant(mode, cfg, fs)
    g = dws_matrix(mode, psi1, psi2)
    if t_ad is None:
        t_ad = attitude_matrix(mode) if cfg["attitude_determination"] == "nominal" else np.linalg.inv(g)
    sensor = _static(np.block([[g, np.zeros((4, 4))], [_measured(g, response), np.eye(4)]]),
                     _vec("pos") + _vec("nd"), _vec("dws") + _vec("meas"), "sensor", fs)
    ad = _static(np.asarray(t_ad, float), _vec("meas"), _vec("est"), "attitude", fs)
    ctrl = build_controllers(mode, cfg, fs)
    delay = _delay(int(cfg["computation_delay"]), fs)
    summ = ct.summing_junction(inputs=["ua", "w"], output="f", dimension=4, name="sum", dt=1.0 / fs)
    return ct.interconnect([plant, sensor, ad, ctrl, delay, summ],
                           inplist=_vec("w") + _vec("nd"), inputs=_vec("w") + _vec("nd"),
                           outlist=_vec("pos") + _vec("dws") + _vec("meas") + _vec("ua"),
                           outputs=_vec("pos") + _vec("dws") + _vec("meas") + _vec("ua"),
                           name="closed_loop")


def _open_loop(mode: str, cfg: dict, fs: float, psi1: float, psi2: float,
               response: np.ndarray | None = None) -> ct.StateSpace:
    """MIMO return path at the plant input: ua (injected) → ucmd delayed (4×4)."""
    plant = build_plant(mode, cfg, fs)
    g = dws_matrix(mode, psi1, psi2)
    t_ad = attitude_matrix(mode) if cfg["attitude_determination"] == "nominal" else np.linalg.inv(g)
    sensor = _static(_measured(g, response), _vec("pos"), _vec("meas"), "sensor", fs)
    ad = _static(np.asarray(t_ad, float), _vec("meas"), _vec("est"), "attitude", fs)
    ctrl = build_controllers(mode, cfg, fs)
    delay = _delay(int(cfg["computation_delay"]), fs)
    delay = ct.ss(delay.A, delay.B, delay.C, delay.D, 1.0 / fs, inputs=_vec("ucmd"),
                  outputs=_vec("r"), name="delay")
    return ct.interconnect([plant, sensor, ad, ctrl, delay], inplist=_vec("f"), inputs=_vec("f"),
                           outlist=_vec("r"), outputs=_vec("r"), name="open_loop")


def loop_transfer(mode: str, cfg: Mapping[str, Any], fs: float, loop: str,
                  psi1: float = math.pi / 6, psi2: float = -math.pi / 6,
                  response: np.ndarray | None = None) -> ct.StateSpace:
    """Loop-at-a-time transfer L_k(z) of ``loop`` broken at its actuator, all other loops
    closed; the closed loop of that channel is 1/(1 + L_k). ``response``: as :func:`closed_loop`."""
    cfg = check_section(cfg)
    fs = check_fs(fs)
    if loop not in LOOPS:
        raise ValueError(f"loop must be one of {LOOPS}, got {loop!r}")
    k = LOOPS.index(loop)
    ol = _open_loop(mode, cfg, fs, psi1, psi2, response)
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


def loop_margins(mode: str, cfg: Mapping[str, Any], fs: float,
                 psi1: float = math.pi / 6, psi2: float = -math.pi / 6,
                 response: np.ndarray | None = None) -> dict[str, dict[str, float]]:
    """Gain, crossover, phase and gain margins of every loop (loop at a time).

    ``gain_margin_db`` is the upper margin (gain increase to instability, from the delay and
    the lead pole); ``lower_gain_margin_db`` the gain reduction to instability of these
    conditionally stable (double integrator + integrator) loops, as a negative dB number.
    ``response``: as :func:`closed_loop` (None: the ideal readout of the design).
    """
    cfg = check_section(cfg)
    fs = check_fs(fs)
    resp = None if response is None else tuple(np.asarray(response, float).ravel().tolist())
    key = (mode, fs, json.dumps(cfg, sort_keys=True), float(psi1), float(psi2), resp)
    return copy.deepcopy(_loop_margins_cached(key))


@functools.lru_cache(maxsize=32)
def _loop_margins_cached(key: tuple) -> dict[str, dict[str, float]]:
    mode, fs, cfg_json, psi1, psi2, resp = key
    response = None if resp is None else np.array(resp).reshape(4, 4)
    cfg = json.loads(cfg_json)
    log.debug("loop margins: %s mode at %g Hz, psi = (%g, %g) rad", mode, fs, psi1, psi2)
    inertia = effective_inertias(mode, cfg)
    fc = _crossovers(cfg)
    out = {}
    for k, loop in enumerate(LOOPS):
        lk = loop_transfer(mode, cfg, fs, loop, psi1, psi2, response)
        out[loop] = {
            "gain": controller_gain(inertia[k], fc[k], float(cfg["lead_ratio"])),
            "inertia": float(inertia[k]),
            "crossover_design_hz": float(fc[k]),
            **_margins_siso(lk),
        }
    return out


def spectral_radius(mode: str, cfg: Mapping[str, Any], fs: float,
                    psi1: float = math.pi / 6, psi2: float = -math.pi / 6,
                    response: np.ndarray | None = None) -> float:
    """max |eig| of the discrete closed loop (< 1: stable); ``response`` as :func:`closed_loop`."""
    sys = closed_loop(mode, cfg, fs, psi1, psi2, response=response)
    return float(np.max(np.abs(np.linalg.eigvals(sys.A))))


# ----------------------------------------------------------------------------- noise levels
def input_asds(mode: str, cfg: Mapping[str, Any]) -> np.ndarray:
    """One-sided ASDs of the eight white inputs (w[0..3] in N m/Hz^1/2, nd[0..3] in rad/Hz^1/2)."""
    check_mode(mode)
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


def predicted_asd(f: np.ndarray, mode: str, cfg: Mapping[str, Any], fs: float,
                  psi1: float = math.pi / 6, psi2: float = -math.pi / 6,
                  sources: tuple[str, ...] = ("thruster", "mosa_torque", "dws"),
                  response: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Analytic one-sided ASDs of :data:`LOCAL_OUTPUTS` at ``f`` (Hz): the discrete
    closed-loop transfer functions times the input ASDs (white; the DWS sensing noise with
    its 1/f part, :func:`.readout.sensing_asd`), summed in power over the independent inputs.
    ``sources`` selects which noise sources contribute; ``response`` as :func:`closed_loop`
    (the cubic term, not linear, is not in this model)."""
    cfg = check_section(cfg)
    fs = check_fs(fs)
    for s in sources:
        if s not in ("thruster", "mosa_torque", "dws"):
            raise ValueError(f"sources: unknown noise source {s!r}")
    sys = closed_loop(mode, cfg, fs, psi1, psi2, response=response)
    asd_in = input_asds(mode, cfg)
    keep = np.zeros(8, bool)
    keep[:3] = "thruster" in sources
    keep[3] = "mosa_torque" in sources
    keep[4:] = "dws" in sources
    asd_in = np.where(keep, asd_in, 0.0)
    sel = _output_selector(mode)
    h = np.einsum("oj,jif->oif", sel, frequency_response(sys, f))
    if float(cfg["dws"]["corner"]) > 0.0:  # coloured sensing noise: the input ASDs depend on f
        asd_f = np.repeat(asd_in[:, None], np.size(f), axis=1)
        asd_f[4:] = sensing_asd(f, cfg) if "dws" in sources else 0.0
        power = np.einsum("oif,if->of", np.abs(h) ** 2, asd_f**2)
    else:
        power = np.einsum("oif,i->of", np.abs(h) ** 2, asd_in**2)
    return {name: np.sqrt(power[j]) for j, name in enumerate(LOCAL_OUTPUTS)}

