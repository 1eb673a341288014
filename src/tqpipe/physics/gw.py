r"""Gravitational-wave signals through the chain (config ``gw:``, default off; ``docs/physics.md``).

**Source.** A monochromatic galactic binary, by default TianQin's reference source
RX J0806.3+1527 (HM Cnc). Its two polarisations at the geocentre (the origin of the orbit
product's geocentric ecliptic frame), with :math:`t` the orbit product's time coordinate:

.. math:: h_+(t) = A\,(1+\cos^2\iota)\cos\Phi(t),\qquad h_\times(t) = 2A\cos\iota\,\sin\Phi(t),
          \qquad \Phi(t) = 2\pi f t + \phi_0,

amplitude :math:`A = 2(G\mathcal M)^{5/3}(\pi f)^{2/3}/(c^4 d)` as tabulated for the
verification binaries, :math:`\iota` the inclination. The Earth's motion about the Sun (a
Doppler shift of 1e-4 of *f* and a slow phase drift) is not modelled: *f* is the frequency at
the geocentre.

**Frame.** :math:`\hat s` (ecliptic longitude λ, latitude β) points at the source, the wave
propagates along :math:`\hat k = -\hat s`. Polarisation basis

.. math:: \hat p = (\sin\beta\cos\lambda, \sin\beta\sin\lambda, -\cos\beta),\quad
          \hat q = (-\sin\lambda, \cos\lambda, 0),\quad \hat p\times\hat q = \hat s,

rotated by the polarisation angle ψ: :math:`\hat u = \cos\psi\,\hat p + \sin\psi\,\hat q`,
:math:`\hat v = -\sin\psi\,\hat p + \cos\psi\,\hat q`;
:math:`e_+ = \hat u\hat u - \hat v\hat v`, :math:`e_\times = \hat u\hat v + \hat v\hat u`.
For TianQin's default orbit :math:`\hat p = \tilde y`, :math:`\hat q = -\tilde x`
(:mod:`tqpipe.physics.orbits`): the constellation plane is the wave's transverse plane.

**Link response** (one-arm, plane wave, flat background). Link ``ij`` is received at
spacecraft i at time t and emitted by j at :math:`t - d_{ij}(t)`; :math:`\hat n_{ij} =
(x_i(t) - x_j(t-d_{ij}))/|\cdot|` is the photon's direction. Its light time grows by
:math:`\frac12\int h_{nn}\,d\lambda` along the path; with the wave's retarded times

.. math:: \xi_r = t - \hat k\cdot x_i(t)/c,\qquad \xi_e = t - d_{ij} - \hat k\cdot x_j(t-d_{ij})/c,

and :math:`\mathcal H_{+,\times}` the time antiderivatives of :math:`h_{+,\times}`, the path
grows by

.. math:: \Delta L_{ij}(t) = \frac{c}{2(1-\hat k\cdot\hat n_{ij})}
          \sum_{P=+,\times} F^P_{ij}\,[\mathcal H_P(\xi_r) - \mathcal H_P(\xi_e)],
          \qquad F^P_{ij} = \hat n_{ij}\cdot e_P\cdot\hat n_{ij}.

Its time derivative is :math:`-c\,y_{ij}` with the standard fractional-frequency response
:math:`y_{ij} = [H_{ij}(\xi_e) - H_{ij}(\xi_r)]/(2(1-\hat k\cdot\hat n_{ij}))`,
:math:`H_{ij} = \hat n h \hat n` (as lisagwresponse, which lisainstrument adds as
:math:`\nu\,y_{ij}` to the received beam). A longer path delays the distant beam, so in the
measurement sign of this pipeline (LISA/pytdi: ``isi_ij = D_ij p_ji - p_ij``, distant minus
local, metres) the ISI of MOSA ij gains :math:`s_{ij} = -\Delta L_{ij} = c\int y_{ij}\,dt`.
Long-wavelength limit (:math:`2\pi f d \ll 1`):
:math:`s_{ij} \approx -\tfrac12\,c\,d_{ij}\,H_{ij}(t - d_{ij}/2)`, whatever :math:`\hat k\cdot\hat n`.

The signal is added to the ISI carrier *and* sideband of every MOSA (both beams share the
path; the sideband's 8.5e-6 larger optical frequency is neglected), so the clock correction,
which reads their difference, does not see it; it is added after the phasemeter filter,
which is flat to its ripple (1.5e-10) below 1.1 Hz, and before any gap is cut.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from .. import labels
from ..config import section_defaults
from ..constants import C

log = logging.getLogger(__name__)

#: the measurements the GW enters (the beams of the inter-satellite interferometer)
GW_VARIABLES = ("isi_carrier", "isi_sideband")


@dataclass(frozen=True)
class GalacticBinary:
    """A monochromatic binary (SI units, angles in rad)."""

    frequency: float
    amplitude: float
    inclination: float
    polarization: float
    initial_phase: float
    longitude: float
    latitude: float
    name: str = ""

    @classmethod
    def from_config(cls, gw_cfg: Mapping[str, Any] | None, orbit_cfg: Mapping[str, Any] | None = None
                    ) -> "GalacticBinary":
        """From the ``gw`` section; a sky position left null is the orbit's source
        (``orbit_cfg``, required then: :func:`resolve_sky`)."""
        gb = resolve_sky(gw_cfg, orbit_cfg)["galactic_binary"]
        if not float(gb["frequency"]) > 0:
            raise ValueError(f"gw.galactic_binary.frequency must be > 0 Hz, got {gb['frequency']!r}")
        if not -90.0 <= float(gb["latitude"]) <= 90.0:
            raise ValueError(f"gw.galactic_binary.latitude must be in [-90, 90] deg, got {gb['latitude']!r}")
        return cls(float(gb["frequency"]), float(gb["amplitude"]), np.deg2rad(gb["inclination"]),
                   np.deg2rad(gb["polarization"]), np.deg2rad(gb["initial_phase"]), np.deg2rad(gb["longitude"]),
                   np.deg2rad(gb["latitude"]), str(gb["name"]))

    @property
    def plus_amplitude(self) -> float:
        """Peak of h₊: A (1 + cos² ι)."""
        return self.amplitude * (1.0 + np.cos(self.inclination) ** 2)

    @property
    def cross_amplitude(self) -> float:
        """Peak of h×: 2 A cos ι."""
        return 2.0 * self.amplitude * np.cos(self.inclination)

    def phase(self, t: np.ndarray) -> np.ndarray:
        """Φ(t) = 2π f t + φ₀ (rad)."""
        return 2 * np.pi * self.frequency * np.asarray(t, dtype=float) + self.initial_phase

    def strain(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """h₊(t), h×(t) at the geocentre."""
        ph = self.phase(t)
        return self.plus_amplitude * np.cos(ph), self.cross_amplitude * np.sin(ph)

    def strain_integral(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r"""The antiderivatives :math:`\mathcal H_+, \mathcal H_\times` (s) of h₊, h× (zero mean)."""
        ph = self.phase(t)
        w = 2 * np.pi * self.frequency
        return self.plus_amplitude * np.sin(ph) / w, -self.cross_amplitude * np.cos(ph) / w


def resolve_sky(gw_cfg: Mapping[str, Any] | None, orbit_cfg: Mapping[str, Any] | None = None) -> dict:
    """The ``gw`` section merged onto the schema's defaults, its null ``longitude``/``latitude``
    replaced by ``orbit_cfg``'s ``source_longitude``/``source_latitude`` (TianQin points at
    RX J0806.3+1527). A null position without ``orbit_cfg`` is an error: the orbit's defaults
    need not be the run's."""
    defaults = section_defaults("gw")
    cfg = {**defaults, **dict(gw_cfg or {})}
    gb = {**defaults["galactic_binary"], **dict(cfg.get("galactic_binary") or {})}
    for key, orbit_key in (("longitude", "source_longitude"), ("latitude", "source_latitude")):
        if gb[key] is None:
            if orbit_cfg is None:
                raise ValueError(f"gw.galactic_binary.{key} is null (the orbit's source): give the orbit config")
            gb[key] = float({**section_defaults("orbit"), **dict(orbit_cfg)}[orbit_key])
    return {**cfg, "galactic_binary": gb}


def source_direction(longitude: float, latitude: float) -> np.ndarray:
    """Unit vector ŝ towards ecliptic (longitude, latitude) (rad)."""
    return np.array([np.cos(latitude) * np.cos(longitude), np.cos(latitude) * np.sin(longitude), np.sin(latitude)])


def polarization_tensors(src: GalacticBinary) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(k̂, e₊, e×): propagation direction and the two polarisation tensors (3, 3)."""
    lam, beta, psi = src.longitude, src.latitude, src.polarization
    p = np.array([np.sin(beta) * np.cos(lam), np.sin(beta) * np.sin(lam), -np.cos(beta)])
    q = np.array([-np.sin(lam), np.cos(lam), 0.0])
    u = np.cos(psi) * p + np.sin(psi) * q
    v = -np.sin(psi) * p + np.cos(psi) * q
    return -source_direction(lam, beta), np.outer(u, u) - np.outer(v, v), np.outer(u, v) + np.outer(v, u)


def _positions(orbits: xr.Dataset) -> tuple[np.ndarray, np.ndarray]:
    """The orbit grid and the spacecraft positions on it, (sc, time, xyz) m."""
    if "position" not in orbits:
        raise ValueError("orbits: the GW response needs variable 'position' (sc, time, xyz); "
                         "an imported lisainstrument file has none")
    pos = orbits["position"].sel(sc=list(labels.SPACECRAFT), xyz=["x", "y", "z"]).transpose("sc", "time", "xyz")
    return orbits["time"].values, pos.values


def _interp_position(t_grid: np.ndarray, pos: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Position (len(t), 3) at the times ``t`` by linear interpolation of the orbit grid (at
    fs = 5 Hz the chord error |a| dt²/8 is 2e-4 m: 7e-13 s of light time)."""
    if t.min() < t_grid[0] or t.max() > t_grid[-1]:
        raise ValueError(f"GW response: emission times {t.min():g}..{t.max():g} s leave the orbit grid "
                         f"({t_grid[0]:g}..{t_grid[-1]:g} s)")
    return np.stack([np.interp(t, t_grid, pos[:, k]) for k in range(3)], axis=1)


def link_geometry(orbits: xr.Dataset, t: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
    """Per link (``labels.LINKS``): the emission time ``te``, the photon direction ``n`` (len(t), 3)
    and the receiver and emitter positions ``xr``, ``xe`` at reception and emission, from the
    orbit product's positions and light travel times (``t`` on its grid)."""
    t_grid, pos = _positions(orbits)
    t = np.asarray(t, dtype=float)
    idx = np.searchsorted(t_grid, t)
    if np.any(idx >= t_grid.size) or not np.allclose(t_grid[np.minimum(idx, t_grid.size - 1)], t, rtol=0, atol=1e-9):
        raise ValueError("GW response: the measurement times are not on the orbit grid")
    out = {}
    for link in labels.LINKS:
        i, j = int(labels.receiver(link)) - 1, int(labels.emitter(link)) - 1
        d = orbits["ltt"].sel(link=link).values[idx]
        te = t - d
        xr_, xe = pos[i][idx], _interp_position(t_grid, pos[j], te)
        n = xr_ - xe
        out[link] = {"te": te, "n": n / np.linalg.norm(n, axis=1)[:, None], "xr": xr_, "xe": xe}
    return out


def link_response(src: GalacticBinary, orbits: xr.Dataset, t: np.ndarray) -> np.ndarray:
    r"""The GW term :math:`s_{ij} = -\Delta L_{ij}` (m) of the ISI of every MOSA, (6, len(t)) in
    ``labels.MOSAS`` order, at reception times ``t`` (on the orbit grid); module docstring."""
    k, e_plus, e_cross = polarization_tensors(src)
    geo = link_geometry(orbits, t)
    out = np.empty((len(labels.MOSAS), np.size(t)))
    for m, link in enumerate(labels.MOSAS):
        g = geo[link]
        n = g["n"]
        f_plus = np.einsum("ta,ab,tb->t", n, e_plus, n)
        f_cross = np.einsum("ta,ab,tb->t", n, e_cross, n)
        xi_r = np.asarray(t, dtype=float) - g["xr"] @ k / C
        xi_e = g["te"] - g["xe"] @ k / C
        hp_r, hc_r = src.strain_integral(xi_r)
        hp_e, hc_e = src.strain_integral(xi_e)
        factor = C / (2.0 * (1.0 - n @ k))
        out[m] = -factor * (f_plus * (hp_r - hp_e) + f_cross * (hc_r - hc_e))
    return out


def gw_signal(orbits: xr.Dataset, t: np.ndarray, gw_cfg: Mapping[str, Any] | None,
              orbit_cfg: Mapping[str, Any] | None = None) -> np.ndarray:
    """The ISI GW terms (6, len(t)) m of the source of ``gw_cfg`` (its galactic binary, whether
    or not ``gw.enabled``)."""
    src = GalacticBinary.from_config(gw_cfg, orbit_cfg)
    return link_response(src, orbits, t)


def add_gw(measurements: xr.Dataset, orbits: xr.Dataset, gw_cfg: Mapping[str, Any] | None,
           orbit_cfg: Mapping[str, Any] | None = None) -> xr.Dataset:
    """The measurement product with the GW added to the ISI carrier and sideband of every MOSA
    (the input unchanged, the same object, when ``gw.enabled`` is false)."""
    cfg = {**section_defaults("gw"), **dict(gw_cfg or {})}
    if not cfg["enabled"]:
        return measurements
    src = GalacticBinary.from_config(cfg, orbit_cfg)
    signal = link_response(src, orbits, measurements["time"].values)
    ds = measurements.copy()
    for name in GW_VARIABLES:  # new arrays: the input product stays as it was
        da = ds[name].transpose("mosa", "time")
        ds[name] = da.copy(data=da.values + signal[_rows(da)])
    ds.attrs.update(gw_source=src.name, gw_frequency=src.frequency, gw_amplitude=src.amplitude,
                    gw_inclination=float(np.rad2deg(src.inclination)),
                    gw_polarization=float(np.rad2deg(src.polarization)),
                    gw_initial_phase=float(np.rad2deg(src.initial_phase)),
                    gw_longitude=float(np.rad2deg(src.longitude)), gw_latitude=float(np.rad2deg(src.latitude)))
    log.info("GW %s: f = %g Hz, A = %g; ISI term up to %.3g m", src.name, src.frequency, src.amplitude,
             np.abs(signal).max())
    return ds


def gw_only_measurements(measurements: xr.Dataset, orbits: xr.Dataset, gw_cfg: Mapping[str, Any],
                         orbit_cfg: Mapping[str, Any] | None = None) -> xr.Dataset:
    """A measurement product that carries the GW alone: ISI carrier and sideband = the GW term,
    every other interferometer zero, the frequency plan of ``measurements`` (TDI is linear in the
    interferometers, so its channels of this product are the signal's part of the full one's)."""
    signal = gw_signal(orbits, measurements["time"].values, gw_cfg, orbit_cfg)
    if "valid" in measurements:  # nothing is recorded in a gap, the GW neither
        signal = signal * measurements["valid"].values.astype(bool)
    ds = measurements.copy()
    for name in ("isi_carrier", "tmi_carrier", "rfi_carrier", "isi_sideband", "tmi_sideband", "rfi_sideband",
                 "ttl_true"):
        da = ds[name].transpose("mosa", "time")
        ds[name] = da.copy(data=signal[_rows(da)] if name in GW_VARIABLES else np.zeros(da.shape))
    return ds


def _rows(da: xr.DataArray) -> list[int]:
    """Rows of a (6, n) array in ``labels.MOSAS`` order that match the MOSAs of ``da``."""
    return [list(labels.MOSAS).index(str(m)) for m in da["mosa"].values]
