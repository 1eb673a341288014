"""Rigid-body mechanics of one satellite: mass matrices, DWS kinematics, attitude determination."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ._checks import check_mode


def mass_matrices(mode: str, cfg: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Physical yaw mass matrix M (Φ, α1, α2), the mode's embedding E (3×2) and the inverse
    generalized mass of the four controlled degrees (roll, pitch, yaw, μ), 4×4."""
    check_mode(mode)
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
    check_mode(mode)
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

