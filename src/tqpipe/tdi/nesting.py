r"""Numba kernels of a plan's nested shifts, by blocks of samples.

One nesting step is :math:`\tau'_n = \tau_n + s(n - \tau_n)`, the atomic shift :math:`s`
(samples) Lagrange-interpolated at the nested time with the delay order (2h points):

.. math::  s(n - \tau_n) \approx s_{k} + \sum_j w_j(\epsilon)\,(s_{k - h + 1 + j} - s_k),

the sum taken in j order (:func:`tqpipe.tdi.kernels._interp_shift` and ``_nest``).  For a
block whose :math:`\lfloor\tau\rfloor` is the same throughout, with no sample exactly on a
node and every stencil inside the series, the block's stencils form one window and each
step runs along the block's samples (vectorised, the same operations per sample); any
other block is done sample by sample with ``_interp_shift``'s own code.  The result has
the bits of ``_nest``.

:func:`valid_bounds` gives, for one total shift, the first and last sample whose
signal stencil (order 2h' - 1) lies inside the data and how many samples in between do.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .kernels import _denominators, _split, _weights_fast

BLOCK = 256


@nb.njit(cache=True, boundscheck=False, error_model="numpy")
def _regular(tau: np.ndarray, i0: int, L: int, n: int, h: int, eps: np.ndarray) -> tuple:
    """eps of samples i0 … i0+L-1 and whether the block is regular (one integer part, no
    node hit, finite, stencils inside 0 … n-1); returns (k_0 - i0, regular)."""
    t0 = tau[i0]
    if not np.isfinite(t0):
        return 0, False
    f0 = np.floor(t0)
    regular = True
    for i in range(L):
        t = tau[i0 + i]
        ti = np.floor(t)
        tf = t - ti
        eps[i] = 1.0 - tf
        if tf == 0.0 or ti != f0:  # also false for NaN
            regular = False
    off = -int(f0) - 1
    if i0 + off - (h - 1) < 0 or i0 + L - 1 + off + h > n - 1:
        regular = False
    return off, regular


@nb.njit(cache=True, boundscheck=False, error_model="numpy", inline="always")
def _nest_regular(tau: np.ndarray, y: np.ndarray, i0: int, L: int, off: int, eps: np.ndarray,
                  invden: np.ndarray, out: np.ndarray, h: int) -> None:
    """out[i0 + i] = (y_k + sum_j w_j (y_{k-h+1+j} - y_k)) + tau[i0 + i], k = i0 + i + off."""
    nt = 2 * h
    n4 = nt - nt % 4
    for i in range(L):
        e = eps[i]
        p0 = p1 = p2 = p3 = 1.0
        for j in range(0, n4, 4):
            p0 *= e - (j - (h - 1))
            p1 *= e - (j + 1 - (h - 1))
            p2 *= e - (j + 2 - (h - 1))
            p3 *= e - (j + 3 - (h - 1))
        for j in range(n4, nt):
            p0 *= e - (j - (h - 1))
        p = (p0 * p1) * (p2 * p3)
        k = i0 + i + off
        ref = y[k]
        acc = 0.0
        for j in range(nt):
            acc += p * invden[j] / (e - (j - (h - 1))) * (y[k - (h - 1) + j] - ref)
        out[i0 + i] = (ref + acc) + tau[i0 + i]


@nb.njit(cache=True, boundscheck=False, error_model="numpy")
def _nest_sample(tau: np.ndarray, y: np.ndarray, i: int, h: int, invden: np.ndarray, w: np.ndarray) -> float:
    """One sample of ``_nest`` (``_interp_shift`` of y at i - tau[i], plus tau[i]); NaN outside."""
    n = y.shape[0]
    si = tau[i]
    if not np.isfinite(si):
        return np.nan
    ki, eps = _split(i, si)
    if eps == 0.0:
        return (y[ki] if 0 <= ki <= n - 1 else np.nan) + si
    if ki - (h - 1) < 0 or ki + h > n - 1:
        return np.nan
    _weights_fast(eps, h, invden, w)
    ref = y[ki]
    acc = 0.0
    b0 = ki - (h - 1)
    for j in range(2 * h):
        acc += w[j] * (y[b0 + j] - ref)
    return (ref + acc) + si


@nb.njit(cache=True, boundscheck=False, error_model="numpy")
def _nest_blocks(tau: np.ndarray, y: np.ndarray, out: np.ndarray, h: int) -> None:
    n = tau.shape[0]
    invden = _denominators(h)
    eps = np.empty(BLOCK)
    w = np.empty(2 * h)
    for i0 in range(0, n, BLOCK):
        L = min(BLOCK, n - i0)
        off, regular = _regular(tau, i0, L, n, h, eps)
        if regular and h == 3:  # delay order 5, the default: a constant stencil length
            _nest_regular(tau, y, i0, L, off, eps, invden, out, 3)
        elif regular:
            _nest_regular(tau, y, i0, L, off, eps, invden, out, h)
        else:
            for i in range(i0, i0 + L):
                out[i] = _nest_sample(tau, y, i, h, invden, w)


def nest_into(tau: np.ndarray, shift: np.ndarray, h: int, out: np.ndarray) -> np.ndarray:
    r"""``out`` = :math:`\tau + s(n - \tau)` (samples), NaN where undefined; the bits of ``_nest``."""
    _nest_blocks(tau, shift, out, int(h))
    return out


@nb.njit(cache=True, boundscheck=False)
def valid_bounds(tau: np.ndarray, n_data: int, h: int) -> tuple:
    """(first, last, count) of the samples i whose stencil (2h points around i - tau[i]) lies
    inside 0 … n_data-1 (``_valid_mask``'s condition); (-1, -1, 0) if none."""
    first = -1
    last = -1
    count = 0
    for i in range(tau.shape[0]):
        t = tau[i]
        if not np.isfinite(t):
            continue
        ki, eps = _split(i, t)
        if ki - (h - 1) >= 0 and ki + h <= n_data - 1:
            if first < 0:
                first = i
            last = i
            count += 1
    return first, last, count
