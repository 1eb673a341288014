r"""TianQin orbits, light travel times and opening angles (``docs/stages.md``).

Geometry (Hu et al. 2018, CQG 35 095008): three satellites on one geocentric orbit of
semi-major axis :math:`R`, 120° apart, whose plane normal points at RX J0806.3+1527
(ecliptic longitude :math:`\lambda`, latitude :math:`\beta`). In ecliptic coordinates the
orbital plane is spanned by

.. math::  \tilde x = (\sin\lambda, -\cos\lambda, 0), \quad
           \tilde y = (\cos\lambda\sin\beta, \sin\lambda\sin\beta, -\cos\beta),

with :math:`\tilde x \times \tilde y` the source direction. Satellite *n* has mean longitude
:math:`\alpha_n = 2\pi t/P + \kappa_n`, :math:`\kappa_n = 2\pi(n-1)/3 + \kappa_0`, and Kepler
period :math:`P = 2\pi\sqrt{R^3/GM_\oplus}`. Eccentricity is treated *exactly*: Kepler's
equation :math:`M = E - e\sin E` is solved by Newton iteration for the mean anomaly
:math:`M_n = \alpha_n - \omega` (:math:`\omega`: argument of perigee in the plane, measured
from :math:`\tilde x`), which contains the first- and second-order terms in *e* of Hu et al.
and all higher ones. With all three satellites on one ellipse the vertex angles breathe
(≈ ±0.1° for e ≈ 2e-3) while a circular orbit keeps an exact equilateral triangle.

Light travel time of link ``ij`` (received at i at time t, emitted by j) solves
:math:`c\,d = |x_i(t) - x_j(t-d)|` by fixed-point iteration; its rate follows from implicit
differentiation, :math:`\dot d = \hat n\cdot(v_i(t) - v_j(t-d)) / (c - \hat n\cdot v_j(t-d))`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import xarray as xr

from .. import labels
from ..config import section_defaults
from ..constants import C, GM_EARTH
from ..io import cf_attrs
from ..rng import stream_rng
from ..steplog import logged

log = logging.getLogger(__name__)

@dataclass(frozen=True)
class OrbitParams:
    """Orbit parameters in SI units (angles converted to rad)."""

    radius: float
    eccentricity: float
    perigee_argument: float  # rad
    source_longitude: float  # rad
    source_latitude: float  # rad
    initial_phase: float  # rad
    t0: float

    @classmethod
    def from_config(cls, cfg: dict) -> "OrbitParams":
        full = {**section_defaults("orbit"), **cfg}
        if not full["radius"] > 0:
            raise ValueError(f"orbit.radius must be positive, got {full['radius']!r}")
        if not 0 <= full["eccentricity"] < 1:
            raise ValueError(f"orbit.eccentricity must be in [0, 1), got {full['eccentricity']!r}")
        return cls(
            radius=float(full["radius"]),
            eccentricity=float(full["eccentricity"]),
            perigee_argument=np.deg2rad(full["perigee_argument"]),
            source_longitude=np.deg2rad(full["source_longitude"]),
            source_latitude=np.deg2rad(full["source_latitude"]),
            initial_phase=np.deg2rad(full["initial_phase"]),
            t0=float(full["t0"]),
        )

    @property
    def period(self) -> float:
        """Kepler period (s)."""
        return 2 * np.pi * np.sqrt(self.radius**3 / GM_EARTH)

    def plane_basis(self) -> tuple[np.ndarray, np.ndarray]:
        """Orthonormal in-plane vectors (x̃, ỹ) in ecliptic coordinates."""
        lam, beta = self.source_longitude, self.source_latitude
        xt = np.array([np.sin(lam), -np.cos(lam), 0.0])
        yt = np.array([np.cos(lam) * np.sin(beta), np.sin(lam) * np.sin(beta), -np.cos(beta)])
        return xt, yt

    def normal(self) -> np.ndarray:
        """Unit normal of the orbital plane (points at the reference source)."""
        xt, yt = self.plane_basis()
        return np.cross(xt, yt)


def solve_kepler(mean_anomaly: np.ndarray, e: float, tol: float = 1e-15) -> np.ndarray:
    """Eccentric anomaly E with M = E − e sin E (Newton, to ``tol`` rad)."""
    m = np.asarray(mean_anomaly, dtype=float)
    ecc = m + e * np.sin(m)
    for _ in range(50):
        step = (ecc - e * np.sin(ecc) - m) / (1 - e * np.cos(ecc))
        ecc = ecc - step
        if np.max(np.abs(step), initial=0.0) < tol:
            break
    return ecc


def sc_state(p: OrbitParams, sc: int, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position (m) and velocity (m/s) of spacecraft ``sc`` (1, 2, 3); shape (len(t), 3)."""
    t = np.asarray(t, dtype=float)
    n_mean = 2 * np.pi / p.period
    kappa = 2 * np.pi * (sc - 1) / 3 + p.initial_phase
    mean_anom = n_mean * (t + p.t0) + kappa - p.perigee_argument
    e = p.eccentricity
    ecc = solve_kepler(mean_anom, e)
    a = p.radius
    b = a * np.sqrt(1 - e**2)
    # perifocal coordinates (u along perigee, w 90° ahead in the direction of motion)
    u = a * (np.cos(ecc) - e)
    w = b * np.sin(ecc)
    edot = n_mean / (1 - e * np.cos(ecc))
    du = -a * np.sin(ecc) * edot
    dw = b * np.cos(ecc) * edot
    xt, yt = p.plane_basis()
    cw, sw = np.cos(p.perigee_argument), np.sin(p.perigee_argument)
    ex = cw * xt + sw * yt  # perigee direction
    ey = -sw * xt + cw * yt
    pos = np.outer(u, ex) + np.outer(w, ey)
    vel = np.outer(du, ex) + np.outer(dw, ey)
    return pos, vel


def light_travel_times(p: OrbitParams, t: np.ndarray, tol: float = 1e-15
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Light travel times d_ij(t) (s) and rates ḋ_ij(t) for every link; shape (6, len(t))."""
    t = np.asarray(t, dtype=float)
    ltt = np.empty((len(labels.LINKS), t.size))
    rate = np.empty_like(ltt)
    for n, link in enumerate(labels.LINKS):
        i, j = int(labels.receiver(link)), int(labels.emitter(link))
        xi, vi = sc_state(p, i, t)
        d = np.linalg.norm(xi - sc_state(p, j, t)[0], axis=1) / C
        for _ in range(50):
            xj, _ = sc_state(p, j, t - d)
            d_new = np.linalg.norm(xi - xj, axis=1) / C
            converged = np.max(np.abs(d_new - d)) < tol
            d = d_new
            if converged:
                break
        else:  # pragma: no cover - the map contracts by |v|/c ~ 1e-5 per step
            raise RuntimeError(f"light travel time of link {link} did not converge")
        xj, vj = sc_state(p, j, t - d)
        nhat = (xi - xj) / np.linalg.norm(xi - xj, axis=1)[:, None]
        rate[n] = np.einsum("tk,tk->t", nhat, vi - vj) / (C - np.einsum("tk,tk->t", nhat, vj))
        ltt[n] = d
    return ltt, rate


def ranging_biases(cfg: dict, seed: int) -> np.ndarray:
    """Ranging/delay-knowledge biases b_ij (s) per link in MOSA order.

    ``distribution``: ``uniform`` (each link uniform in ±magnitude, own random stream),
    ``constant`` (every link +magnitude) or ``values`` (explicit per-link mapping).
    """
    spec = {**section_defaults("orbit")["ranging_bias"], **(cfg or {})}
    kind = spec["distribution"]
    mag = float(spec.get("magnitude", 0.0))
    if kind == "uniform":
        return np.array([stream_rng(seed, "ranging_bias", link).uniform(-mag, mag)
                         for link in labels.LINKS])
    if kind == "constant":
        return np.full(len(labels.LINKS), mag)
    if kind == "values":
        values = spec.get("values") or {}
        missing = [link for link in labels.LINKS if link not in values]
        if missing:
            raise ValueError(f"orbit.ranging_bias.values lacks links {missing}")
        return np.array([float(values[link]) for link in labels.LINKS])
    raise ValueError(f"orbit.ranging_bias.distribution: unknown value {kind!r}")


def time_grid(duration: float, fs: float) -> np.ndarray:
    """Sample times n/fs, n = 0 … round(duration·fs) − 1 (s)."""
    if not fs > 0:
        raise ValueError(f"fs must be positive, got {fs!r}")
    if not duration > 0:
        raise ValueError(f"duration must be positive, got {duration!r}")
    n = int(round(duration * fs))
    return np.arange(n) / fs


def vertex_angles(pos: np.ndarray) -> np.ndarray:
    """Interior angle (rad) at each spacecraft; ``pos`` shaped (sc, time, xyz)."""
    out = np.empty(pos.shape[:2])
    for n, sc in enumerate(labels.SPACECRAFT):
        i, j, k = (int(s) - 1 for s in labels.cyclic_triple(sc))
        a = pos[j] - pos[i]
        b = pos[k] - pos[i]
        cosang = np.einsum("tk,tk->t", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
        out[n] = np.arccos(np.clip(cosang, -1.0, 1.0))
    return out


@logged("orbits: positions, light travel times, breathing angles")
def simulate_orbits(duration: float, fs: float, cfg: dict, seed: int) -> xr.Dataset:
    """Orbit product (``results/orbits.nc``, contract in ``docs/stages.md``) as an xarray Dataset."""
    p = OrbitParams.from_config(cfg)
    t = time_grid(duration, fs)
    pos = np.empty((3, t.size, 3))
    vel = np.empty_like(pos)
    for n in range(3):
        pos[n], vel[n] = sc_state(p, n + 1, t)
    tol = float({**section_defaults("orbit"), **cfg}["ltt_tolerance"])
    ltt, rate = light_travel_times(p, t, tol=tol)
    arm = np.empty_like(ltt)
    for n, link in enumerate(labels.LINKS):
        i, j = int(labels.receiver(link)) - 1, int(labels.emitter(link)) - 1
        arm[n] = np.linalg.norm(pos[i] - pos[j], axis=1)
    vert = vertex_angles(pos)
    psi = np.empty((len(labels.MOSAS), t.size))
    for n, mosa in enumerate(labels.MOSAS):
        half = vert[int(labels.receiver(mosa)) - 1] / 2
        psi[n] = half if labels.is_left(mosa) else -half
    bias = ranging_biases(cfg.get("ranging_bias", {}), seed)

    coords = {
        "time": ("time", t, cf_attrs("s", "time since start (geocentric coordinate time)")),
        "sc": ("sc", list(labels.SPACECRAFT), cf_attrs("1", "spacecraft label")),
        "link": ("link", list(labels.LINKS), cf_attrs("1", "link label ij: received at i, emitted by j")),
        "mosa": ("mosa", list(labels.MOSAS), cf_attrs("1", "MOSA label ij: on spacecraft i pointing to j")),
        "xyz": ("xyz", ["x", "y", "z"], cf_attrs("1", "geocentric ecliptic Cartesian axis")),
    }
    data = {
        "position": (("sc", "time", "xyz"), pos, cf_attrs("m", "spacecraft position, geocentric ecliptic")),
        "velocity": (("sc", "time", "xyz"), vel, cf_attrs("m s-1", "spacecraft velocity, geocentric ecliptic")),
        "ltt": (("link", "time"), ltt, cf_attrs("s", "light travel time d_ij at reception time")),
        "ltt_rate": (("link", "time"), rate, cf_attrs("1", "time derivative of the light travel time")),
        "armlength": (("link", "time"), arm, cf_attrs("m", "instantaneous distance between receiver and emitter")),
        "vertex_angle": (("sc", "time"), vert, cf_attrs("rad", "interior angle of the constellation at the spacecraft")),
        "psi": (("mosa", "time"), psi, cf_attrs("rad", "MOSA opening angle about the spacecraft x axis (+ left, - right)")),
        "ranging_bias": (("link",), bias, cf_attrs("s", "ranging (delay knowledge) bias added to ltt for TDI")),
    }
    attrs = {
        "period": p.period,
        "radius": p.radius,
        "eccentricity": p.eccentricity,
        "sampling_rate": float(fs),
        "kepler_solver": "exact (Newton iteration on Kepler's equation)",
    }
    return xr.Dataset(data_vars=data, coords=coords, attrs=attrs)


def tdi_delays(orbits: xr.Dataset, time: np.ndarray, use_ranging_bias: bool) -> np.ndarray:
    """Delays TDI uses on the grid ``time`` of an orbit product: ltt (+ ranging bias), (6, n) s."""
    ltt = orbits["ltt"].sel(link=list(labels.LINKS), time=time).values
    if use_ranging_bias:
        ltt = ltt + orbits["ranging_bias"].sel(link=list(labels.LINKS)).values[:, None]
    return ltt
