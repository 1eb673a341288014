"""The closed-loop jitter product of the three satellites (and its noise-only realisation)."""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from ... import labels
from ...rng import stream_rng
from ._checks import AXES, check_fs, check_mode, check_positive, check_section
from .control import input_asds, loop_margins, spectral_radius
from .kernel import simulate_satellite
from .readout import RESPONSE_KEYS, DwsReadout, SatelliteReadout, cubic_slope_change, dws_readout
from .mechanics import mass_matrices
from .setpoints import band_correlation, modulation_signal, second_derivative, setpoints

log = logging.getLogger(__name__)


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


@dataclass(frozen=True)
class _Run:
    """What every satellite of one closed-loop run shares: the grid (``n_tr`` transient
    samples before the ``n`` kept ones), the configuration and the disturbance levels."""

    mode: str
    cfg: Mapping[str, Any]
    fs: float
    seed: int
    n: int
    n_tr: int
    std_thr: float     # per-sample std of the thruster torque noise
    std_mot: float     # ... of the MOSA motor torque noise
    std_dws: float     # ... of the DWS sensing noise (its white part)
    mod_all: np.ndarray  # MOSA yaw set-point modulation (mosa, transient + kept samples)
    readout: DwsReadout  # the DWS readout beyond white noise (1/f part, response errors)

    @property
    def ntot(self) -> int:
        return self.n_tr + self.n

    def draw(self, std: float, *name: object) -> np.ndarray:
        """White Gaussian samples of one named disturbance stream over the whole span."""
        x = stream_rng(self.seed, "closedloop", *name).standard_normal(self.ntot)
        return x * std

    def sensing(self, kind: str, mosa: str, angle: str) -> np.ndarray:
        """The DWS sensing noise of one readout angle (``kind`` dws or dws_redundant): the white
        stream, plus the 1/f part on its own stream when ``closed_loop.dws.corner`` > 0."""
        white = self.draw(self.std_dws, kind, mosa, angle)
        return self.readout.sensing(self.seed, self.ntot, self.fs, white, kind, mosa, angle)


def _run(psi: Any, fs: float, duration: float, mode: str, modulation: Any, cfg: Mapping[str, Any],
         seed: int) -> tuple[_Run, np.ndarray, bool]:
    """The checked inputs: the run's shared quantities, psi (mosa, time) and the modulation flag."""
    mode = check_mode(mode)
    fs = check_fs(fs)
    duration = check_positive("duration", duration, "s")
    modulation = _check_modulation(modulation)
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    cfg = check_section(cfg)
    n = int(round(duration * fs))
    if n < 16:
        raise ValueError(f"duration*fs must give at least 16 samples, got {n}")
    psi = _check_psi(psi, n)
    log.info("closed loop: %s mode, modulation %s, %d samples + %d transient at %g Hz, seed %d",
             mode, "on" if modulation else "off", n, int(round(float(cfg["transient"]) * fs)), fs, seed)
    dt = 1.0 / fs
    n_tr = int(round(float(cfg["transient"]) * fs))
    ntot = n_tr + n
    t_all = (np.arange(ntot) - n_tr) * dt
    th, mt, dw = cfg["thruster"], cfg["mosa_torque"], cfg["dws"]
    run = _Run(
        mode=mode, cfg=cfg, fs=fs, seed=seed, n=n, n_tr=n_tr,
        std_thr=float(th["force_asd"]) * float(th["lever_arm"]) * math.sqrt(fs / 2) if th["enabled"] else 0.0,
        std_mot=float(mt["asd"]) * math.sqrt(fs / 2) if mt["enabled"] else 0.0,
        std_dws=float(dw["asd"]) / float(dw["magnification"]) * math.sqrt(fs / 2) if dw["enabled"] else 0.0,
        mod_all=modulation_signal(cfg, t_all) if modulation else np.zeros((6, ntot)),
        readout=dws_readout(cfg, fs),
    )
    return run, psi, modulation


def _drive(run: _Run, sc: str, a1: np.ndarray, a2: np.ndarray, phi_ref: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inputs of one satellite's loop over the whole span: the disturbance and reference
    torques w (4, ntot) and the feed-forward torques of the breathing and of the modulation
    on (φ_S, μ), each (2, ntot)."""
    mode, cfg, n_tr, ntot = run.mode, run.cfg, run.n_tr, run.ntot
    left, right = labels.left_mosa(sc), labels.right_mosa(sc)
    il, ir = labels.MOSAS.index(left), labels.MOSAS.index(right)
    m_phys, emb, _ = mass_matrices(mode, cfg)
    qref = np.stack([phi_ref, a1, a2])
    qacc = second_derivative(qref, 1.0 / run.fs)
    # reference forces on (φ_S, μ): −Eᵀ M Q_ref'' (breathing), extended over the transient
    r_b = -emb.T @ m_phys @ qacc
    r_b = np.concatenate([np.repeat(r_b[:, :1], n_tr, axis=1), r_b], axis=1)
    wmod2 = (2 * np.pi * float(cfg["modulation"]["frequency"])) ** 2
    macc = np.stack([np.zeros(ntot), -wmod2 * run.mod_all[il], -wmod2 * run.mod_all[ir]])
    r_m = -emb.T @ m_phys @ macc
    ff_b = -r_b if bool(cfg["breathing_feedforward"]) else np.zeros_like(r_b)
    ff_m = np.stack([np.zeros(ntot), -r_m[1]])  # the MOSA coordinate feeds the modulation forward
    w = np.zeros((4, ntot))
    for k, ax in enumerate(AXES):
        w[k] = run.draw(run.std_thr, "thruster", sc, ax)
    n_left = run.draw(run.std_mot, "mosa_torque", left)
    n_right = run.draw(run.std_mot, "mosa_torque", right)
    w[3] = n_left if mode == "single" else n_left - n_right
    w[2:] += r_b + ff_b + r_m + ff_m
    return w, ff_b, ff_m


def _satellite(run: _Run, s_i: int, psi: np.ndarray, series: dict[str, dict[str, np.ndarray]],
               diag: dict[str, np.ndarray], diagnostics: bool) -> float:
    """Simulate satellite ``s_i``: its rows of ``series`` (sc, mosa and torque series) and of
    ``diag`` (stroke, jitter rms, DWS correlation); returns its closed-loop spectral radius
    (0 without diagnostics)."""
    mode, cfg, fs, n, n_tr = run.mode, run.cfg, run.fs, run.n, run.n_tr
    out, mosa, trq = series["sc"], series["mosa"], series["torque"]
    sc = labels.SPACECRAFT[s_i]
    left, right = labels.left_mosa(sc), labels.right_mosa(sc)
    il, ir = labels.MOSAS.index(left), labels.MOSAS.index(right)
    phi_ref, a1, a2 = setpoints(mode, psi[il], psi[ir], math.radians(float(cfg["locked_opening_angle"])))
    w, ff_b, ff_m = _drive(run, sc, a1, a2, phi_ref)
    nd = np.stack([run.sensing("dws", left, "eta"), run.sensing("dws", left, "phi"),
                   run.sensing("dws", right, "eta"), run.sensing("dws", right, "phi")])
    p1 = np.concatenate([np.full(n_tr, a1[0]), a1])
    p2 = np.concatenate([np.full(n_tr, a2[0]), a2])
    readout = run.readout.satellite(il, ir, run.mod_all)
    pos, ua = simulate_satellite(mode, cfg, fs, w, nd, p1, p2, readout)
    if readout is not None and not np.all(np.isfinite(pos)):
        # a negative cubic folds the response over at |θ| = sqrt((1 + g)/(3|k|)): the loop runs away
        raise ValueError(f"closed_loop.dws.cubic / gain_error / cross_talk: the loop of satellite {sc} diverged "
                         "with this readout response (a negative cubic reverses the DWS slope at large angles)")
    keep = slice(n_tr, None)
    pos, ua, nd = pos[:, keep], ua[:, keep], nd[:, keep]
    m1, m2 = run.mod_all[il][keep], run.mod_all[ir][keep]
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
        er, pr = run.readout.respond(idx, ev, pv)  # ev, pv themselves with an ideal response
        mosa["eta_m"][idx] = er + ne
        mosa["phi_m"][idx] = pr + npv
        # redundant quadrant photodiode: same angles, own sensing noise, ideal response, not in the loop
        mosa["eta_r"][idx] = ev + run.sensing("dws_redundant", labels.MOSAS[idx], "eta")[keep]
        mosa["phi_r"][idx] = pv + run.sensing("dws_redundant", labels.MOSAS[idx], "phi")[keep]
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
    diag["stroke"][il] = np.ptp(a1 + y1)
    diag["stroke"][ir] = np.ptp(a2 + y2)
    diag["jitter_rms"][il] = np.sqrt(np.mean((dyn1 - dyn1.mean()) ** 2))
    diag["jitter_rms"][ir] = np.sqrt(np.mean((dyn2 - dyn2.mean()) ** 2))
    diag["correlation"][s_i] = band_correlation(mosa["phi_m"][il], mosa["phi_m"][ir], fs, cfg["correlation_band"]) \
        if diagnostics and n > 8 * fs / float(cfg["correlation_band"][0]) else float("nan")
    return _radius(run, readout, diagnostics, a1, a2)


def _radius(run: _Run, readout: SatelliteReadout | None, diagnostics: bool, a1: np.ndarray,
            a2: np.ndarray) -> float:
    """Closed-loop spectral radius at the first and last set-point (0 without diagnostics).
    A non-ideal readout is always checked: its gain error or cross-talk can break the loop."""
    response = None if readout is None else readout.response
    radius = 0.0
    for j in ((0, -1) if diagnostics or readout is not None else ()):
        radius = max(radius, spectral_radius(run.mode, run.cfg, run.fs, float(a1[j]), float(a2[j]), response))
    if radius >= 1.0:
        raise ValueError(f"closed_loop.dws.gain_error / cross_talk: the loop is unstable with this readout "
                         f"response (spectral radius {radius:.6g})")
    return radius if diagnostics else 0.0


def simulate_jitter(psi: np.ndarray, fs: float, duration: float, mode: str, modulation: bool,
                    cfg: Mapping[str, Any], seed: int, diagnostics: bool = True) -> xr.Dataset:
    """Closed-loop jitter of the three satellites (product ``results/jitter/{mode}_{modulation}.nc``).

    ``psi`` (mosa, time) are the beam opening angles from the orbit stage on the output time
    grid (``round(duration*fs)`` samples, rad; an array in :data:`labels.MOSAS` order or the
    ``psi`` DataArray of ``orbits.nc``). ``cfg`` is the validated ``closed_loop`` config
    section (:func:`tqpipe.config.validate_config`). A transient of ``cfg['transient']`` s is simulated
    before t = 0 (set-points extrapolated with the first breathing acceleration) and
    discarded. Same inputs ⇒ bit-identical output; the disturbance realisations do not depend
    on ``mode`` or ``modulation``. ``diagnostics=False`` skips the loop margins, spectral radius
    and DWS correlation attributes (for auxiliary simulations that only need the series).
    """
    run, psi, modulation = _run(psi, fs, duration, mode, modulation, cfg, seed)
    n = run.n
    series = {"sc": {k: np.empty((3, n)) for k in ("roll", "pitch", "yaw")},
              "mosa": {k: np.empty((6, n)) for k in ("yaw", "eta", "phi", "eta_m", "phi_m", "eta_r", "phi_r",
                                                     "torque", "setpoint")},
              "torque": {k: np.empty((3, n)) for k in ("roll", "pitch", "yaw")}}
    diag = {"stroke": np.zeros(6), "jitter_rms": np.zeros(6), "correlation": np.zeros(3)}
    radius = 0.0
    for s_i in range(len(labels.SPACECRAFT)):
        radius = max(radius, _satellite(run, s_i, psi, series, diag, diagnostics))
    log.info("closed loop: three satellites simulated; %s", "loop diagnostics" if diagnostics else "no diagnostics")
    attrs = _attributes(run, modulation, diag, radius if diagnostics else float("nan"), diagnostics)
    attrs.update(run.readout.attributes())
    if np.any(run.readout.cubic):
        attrs["dws_cubic_slope_change"] = cubic_slope_change(run.readout, series["mosa"]["eta"], series["mosa"]["phi"])
    return _dataset(series, diag, attrs, run.fs)


def _attributes(run: _Run, modulation: bool, diag: Mapping[str, np.ndarray], radius: float,
                diagnostics: bool) -> dict[str, Any]:
    """Global attributes: the run, its disturbance levels and loop diagnostics (undefined
    numbers left out and listed)."""
    mode, cfg = run.mode, run.cfg
    margins = loop_margins(mode, cfg, run.fs) if diagnostics else {}
    actuated = [labels.MOSAS.index(labels.left_mosa(s)) for s in labels.SPACECRAFT]
    if mode == "symmetric":
        actuated += [labels.MOSAS.index(labels.right_mosa(s)) for s in labels.SPACECRAFT]
    attrs: dict[str, Any] = {
        "mode": mode,
        "modulation": "on" if modulation else "off",
        "fs": run.fs,
        "seed": int(run.seed),
        "transient_discarded": float(run.n_tr * (1.0 / run.fs)),
        "thruster_torque_asd": float(input_asds(mode, cfg)[0]),
        "mosa_torque_asd": float(cfg["mosa_torque"]["asd"]) if cfg["mosa_torque"]["enabled"] else 0.0,
        "dws_sensing_asd": float(input_asds(mode, cfg)[4]),
        "closed_loop_spectral_radius": radius,
        "mosa_stroke": float(diag["stroke"].max()),
        "mosa_jitter_rms": float(np.sqrt(np.mean(diag["jitter_rms"][actuated] ** 2))),
        "dws_phi_measured_band_correlation": diag["correlation"],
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
    return attrs


def _dataset(series: Mapping[str, Mapping[str, np.ndarray]], diag: Mapping[str, np.ndarray],
             attrs: Mapping[str, Any], fs: float) -> xr.Dataset:
    """The jitter product from the simulated series."""
    out, mosa, trq = series["sc"], series["mosa"], series["torque"]
    n = out["roll"].shape[1]
    t_out = np.arange(n) / fs  # identical to tqpipe.physics.orbits.time_grid
    stroke, jit_rms = diag["stroke"], diag["jitter_rms"]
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


#: stream label of the noise-only realisation's seed (kept: it fixes the realisation)
NOISE_ONLY_STREAM = "noise_gram"


def noise_only_seed(seed: int, mode: str) -> int:
    """Seed of the noise-only realisation of ``mode`` derived from the run's ``seed``."""
    return int(stream_rng(seed, NOISE_ONLY_STREAM, check_mode(mode)).integers(2**31))


def noise_only_jitter(psi: np.ndarray, fs: float, duration: float, mode: str, cfg: Mapping[str, Any],
                      seed: int) -> xr.Dataset:
    r"""An independent closed-loop realisation driven by the DWS sensing noise alone
    (product ``results/jitter/{mode}_noise_only.nc``).

    What the instrument model knows about the sensing noise (its level and the loop that feeds
    it into the true angles), without the realisation in the data: the bias-corrected
    estimator takes :math:`G = E[A^\top E]` from it. Thruster and MOSA torque noise are off,
    modulation is off, and the seed is :func:`noise_only_seed` of the run's ``seed``, so the
    realisation depends on the mode, not on the modulation of the data. The sensing noise keeps
    its configured spectrum (white and 1/f: a noise model is what this estimator assumes known);
    the readout response is the nominal one (a known gain error or cross-talk would have been
    calibrated out of the readout, so the model does not carry one).
    """
    cfg = dict(check_section(cfg))
    cfg["thruster"] = dict(cfg["thruster"], enabled=False)
    cfg["mosa_torque"] = dict(cfg["mosa_torque"], enabled=False)
    if not dws_readout(cfg, float(fs)).ideal:
        cfg["dws"] = dict(cfg["dws"], **{key: 0.0 for key in RESPONSE_KEYS})
    sub_seed = noise_only_seed(seed, mode)
    log.info("noise-only closed loop: %s mode, seed %d -> %d", mode, seed, sub_seed)
    return simulate_jitter(psi, fs, duration, mode, False, cfg, sub_seed, diagnostics=False)
