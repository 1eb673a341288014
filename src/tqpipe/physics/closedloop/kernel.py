"""The long closed-loop run of one satellite: a numba kernel of the discrete loop matrices."""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

import numpy as np
from numba import njit

from ._checks import check_fs, check_section
from .control import build_controllers, build_plant
from .mechanics import attitude_matrix
from .readout import SatelliteReadout

log = logging.getLogger(__name__)


@njit(cache=True)
def _respond(x, coef, gy, nd, t, resp, cub, mod, tv, meas):  # pragma: no cover - numba
    """The four loop readouts (η1, φ1, η2, φ2) of a non-ideal primary readout at sample t:
    measured = resp @ true + cub · true³ + nd, each φ then compared with its nominal reading
    of the commanded modulation (−mod), as the ideal loop does implicitly."""
    th, et, ph, mu = x[0], x[1], x[2], x[3]
    tv[0] = -coef[1, t] * th + coef[0, t] * et
    tv[1] = ph + gy[0] * mu - mod[0, t]
    tv[2] = -coef[3, t] * th + coef[2, t] * et
    tv[3] = ph + gy[1] * mu - mod[1, t]
    for i in range(4):
        acc = 0.0
        for k in range(4):
            acc += resp[i, k] * tv[k]
        meas[i] = acc + cub[i] * (tv[i] * tv[i] * tv[i]) + nd[i, t]
    meas[1] += mod[0, t]
    meas[3] += mod[1, t]


@njit(cache=True)
def _kernel(ad, bd, ac, bc, cc, dc, delay, w, nd, coef, tr, ty, gy, resp, cub, mod, ideal,
            pos_out, u_out):  # pragma: no cover - numba
    """Discrete closed loop of one satellite with time-varying DWS kinematics.

    coef (4, N): cos ψ1, sin ψ1, cos ψ2, sin ψ2 per sample; tr (4, Nt), Nt ∈ {1, N}:
    roll/pitch rows of the attitude determination on (η̂1, η̂2); ty (4,): yaw/μ rows on
    (φ̂1, φ̂2); gy (2,): μ coefficient of φ1, φ2. ``ideal``: the readout is true + nd (the
    expressions of the white-noise model, untouched); else :func:`_respond` with resp (4, 4),
    cub (4,) and the modulation mod (2, N).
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
    true4 = np.zeros(4)
    meas = np.zeros(4)
    for t in range(n):
        if ideal:
            th = x[0]
            et = x[1]
            ph = x[2]
            mu = x[3]
            e1 = -coef[1, t] * th + coef[0, t] * et + nd[0, t]
            p1 = ph + gy[0] * mu + nd[1, t]
            e2 = -coef[3, t] * th + coef[2, t] * et + nd[2, t]
            p2 = ph + gy[1] * mu + nd[3, t]
        else:
            _respond(x, coef, gy, nd, t, resp, cub, mod, true4, meas)
            e1, p1, e2, p2 = meas[0], meas[1], meas[2], meas[3]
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


def simulate_satellite(mode: str, cfg: Mapping[str, Any], fs: float, w: np.ndarray,
                       nd: np.ndarray, psi1: np.ndarray | float, psi2: np.ndarray | float,
                       readout: SatelliteReadout | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Run the closed loop of one satellite from rest.

    ``w`` (4, N) generalized disturbance forces (N m), ``nd`` (4, N) DWS sensing noise (rad),
    ``psi1``/``psi2`` the opening-angle set-points of MOSA 1 and 2 (scalars or (N,) arrays,
    rad), ``readout`` the primary readout's response (:meth:`.readout.DwsReadout.satellite`;
    None: ideal, measured = true + nd). Returns ``pos`` (4, N) = (θ_S, η_S, φ_S, μ) and ``ua``
    (4, N) the applied control forces; at constant psi identical (to rounding) with scipy
    ``dlsim`` of :func:`closed_loop` (with ``response=readout.response``).
    """
    cfg = check_section(cfg)
    fs = check_fs(fs)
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
    log.debug("closed-loop kernel: %s mode, %d samples, %s attitude determination", mode, n,
              cfg["attitude_determination"])
    if readout is None:  # unused by the ideal branch
        resp, cub, mod = np.eye(4), np.zeros(4), np.zeros((2, 1))
    else:
        resp, cub, mod = (np.ascontiguousarray(a, dtype=float) for a in (readout.response, readout.cubic,
                                                                          readout.modulation))
        if resp.shape != (4, 4) or cub.shape != (4,) or mod.shape != (2, n):
            raise ValueError(f"readout: response (4, 4), cubic (4,), modulation (2, {n}); got {resp.shape}, "
                             f"{cub.shape}, {mod.shape}")
    pos = np.empty((4, n))
    ua = np.empty((4, n))
    _kernel(np.ascontiguousarray(plant.A), np.ascontiguousarray(plant.B), np.ascontiguousarray(ctrl.A),
            np.ascontiguousarray(ctrl.B), np.ascontiguousarray(ctrl.C), np.ascontiguousarray(ctrl.D),
            int(cfg["computation_delay"]), w, nd, coef, tr, ty, gy, resp, cub, mod, readout is None, pos, ua)
    return pos, ua

