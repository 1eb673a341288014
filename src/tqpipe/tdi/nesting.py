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

from .fused import _stencil_product, threads
from .kernels import _denominators, _split, _weights_fast

BLOCK = 256


@nb.njit(cache=True, boundscheck=False, error_model="numpy")
def _regular(tau: np.ndarray, i0: int, L: int, n: int, h: int, eps: np.ndarray) -> tuple:
    """eps of samples i0 … i0+L-1 and the kind of block: 1 if one integer part, no node
    hit and every stencil inside 0 … n-1; 2 if every tau has the same integer value (an
    exact shift) inside the series; else 0.  Returns (k_0 - i0, kind)."""
    t0 = tau[i0]
    if not np.isfinite(t0):
        return 0, 0
    f0 = np.floor(t0)
    same = True
    onnode = 0
    for i in range(L):
        t = tau[i0 + i]
        ti = np.floor(t)
        tf = t - ti
        eps[i] = 1.0 - tf
        same &= ti == f0  # false for NaN
        onnode += tf == 0.0
    if not same:
        return 0, 0
    if onnode == L:
        off = -int(f0)
        inside = i0 + off >= 0 and i0 + L - 1 + off <= n - 1
        return off, (2 if inside else 0)
    off = -int(f0) - 1
    if onnode or i0 + off - (h - 1) < 0 or i0 + L - 1 + off + h > n - 1:
        return off, 0
    return off, 1


@nb.njit(cache=True, boundscheck=False, error_model="numpy", inline="always")
def _nest_regular(tau: np.ndarray, y: np.ndarray, i0: int, L: int, off: int, eps: np.ndarray,
                  invden: np.ndarray, out: np.ndarray, add: bool, h: int) -> None:
    """out[i0 + i] = (y_k + sum_j w_j (y_{k-h+1+j} - y_k)) (+ tau[i0 + i] if ``add``), k = i0 + i + off."""
    nt = 2 * h
    for i in range(L):
        e = eps[i]
        p = _stencil_product(e, h)
        k = i0 + i + off
        ref = y[k]
        acc = 0.0
        for j in range(nt):
            acc += p * invden[j] / (e - (j - (h - 1))) * (y[k - (h - 1) + j] - ref)
        v = ref + acc
        out[i0 + i] = v + tau[i0 + i] if add else v


@nb.njit(cache=True, boundscheck=False, error_model="numpy")
def _nest_sample(tau: np.ndarray, y: np.ndarray, i: int, h: int, invden: np.ndarray, w: np.ndarray,
                 add: bool) -> float:
    """One sample of ``_interp_shift`` of y at i - tau[i] (plus tau[i] if ``add``: ``_nest``); NaN outside."""
    n = y.shape[0]
    si = tau[i]
    if not np.isfinite(si):
        return np.nan
    ki, eps = _split(i, si)
    if eps == 0.0:
        v = y[ki] if 0 <= ki <= n - 1 else np.nan
        return v + si if add else v
    if ki - (h - 1) < 0 or ki + h > n - 1:
        return np.nan
    _weights_fast(eps, h, invden, w)
    ref = y[ki]
    acc = 0.0
    b0 = ki - (h - 1)
    for j in range(2 * h):
        acc += w[j] * (y[b0 + j] - ref)
    v = ref + acc
    return v + si if add else v


@nb.njit(cache=True, boundscheck=False, error_model="numpy")
def _nest_block(tau: np.ndarray, y: np.ndarray, out: np.ndarray, h: int, i0: int, invden: np.ndarray,
                add: bool) -> None:
    """Samples i0 … i0+BLOCK-1 of :func:`nest_into` (``add``) or :func:`interp_into`."""
    n = tau.shape[0]
    L = min(BLOCK, n - i0)
    eps = np.empty(BLOCK)
    off, kind = _regular(tau, i0, L, n, h, eps)
    if kind == 1 and h == 3:  # delay order 5, the default: a constant stencil length
        _nest_regular(tau, y, i0, L, off, eps, invden, out, add, 3)
    elif kind == 1:
        _nest_regular(tau, y, i0, L, off, eps, invden, out, add, h)
    elif kind == 2:  # exact: y at an integer shift (the first operator of a chain)
        for i in range(i0, i0 + L):
            out[i] = y[i + off] + tau[i] if add else y[i + off]
    else:
        w = np.empty(2 * h)
        for i in range(i0, i0 + L):
            out[i] = _nest_sample(tau, y, i, h, invden, w, add)


@nb.njit(cache=True, boundscheck=False, error_model="numpy")
def _nest_serial(tau: np.ndarray, y: np.ndarray, out: np.ndarray, h: int, add: bool) -> None:
    invden = _denominators(h)
    for blk in range((tau.shape[0] + BLOCK - 1) // BLOCK):
        _nest_block(tau, y, out, h, blk * BLOCK, invden, add)


@nb.njit(cache=True, boundscheck=False, error_model="numpy", parallel=True)
def _nest_parallel(tau: np.ndarray, y: np.ndarray, out: np.ndarray, h: int, add: bool) -> None:
    invden = _denominators(h)
    for blk in nb.prange((tau.shape[0] + BLOCK - 1) // BLOCK):
        _nest_block(tau, y, out, h, blk * BLOCK, invden, add)


def nest_into(tau: np.ndarray, shift: np.ndarray, h: int, out: np.ndarray) -> np.ndarray:
    r"""``out`` = :math:`\tau + s(n - \tau)` (samples), NaN where undefined; the bits of ``_nest``
    (blocks are independent: the same bits on any number of threads)."""
    (_nest_parallel if threads() > 1 else _nest_serial)(tau, shift, out, int(h), True)
    return out


def interp_into(tau: np.ndarray, y: np.ndarray, h: int, out: np.ndarray) -> np.ndarray:
    """``out`` = y (Lagrange, 2h points) at n - tau[n], NaN where undefined: the bits of
    ``_interp_shift(y, arange(n), tau, h)``."""
    (_nest_parallel if threads() > 1 else _nest_serial)(tau, y, out, int(h), False)
    return out


@nb.njit(cache=True, boundscheck=False)
def _max_update(new: np.ndarray, old: np.ndarray) -> float:
    """max |new - old| over the samples where both are finite (0 if none)."""
    err = 0.0
    for i in range(new.shape[0]):
        if np.isfinite(new[i]) and np.isfinite(old[i]):
            e = abs(new[i] - old[i])
            if e > err:
                err = e
    return err


def advance(d: np.ndarray, h: int, tol: float, maxiter: int) -> tuple[np.ndarray, int, float]:
    """Solve a_n = d(n + a_n) (samples) by fixed-point iteration, NaN where undefined: the
    iterates, count and last update of ``kernels._advance``, each step by blocks."""
    a = d.copy()
    neg = np.empty_like(a)
    new = np.empty_like(a)
    it = 0
    err = np.inf
    while it < maxiter:
        np.negative(a, out=neg)
        interp_into(neg, d, h, new)
        err = _max_update(new, a)
        a, new = new, a
        it += 1
        if err <= tol:
            break
    return a, it, float(err)


@nb.njit(cache=True, boundscheck=False, error_model="numpy")
def _stencil_inside(t: float, i: int, n_data: int, h: int) -> bool:
    """``_valid_mask``'s condition without branches: the 2h stencil around i - t inside the data."""
    ti = np.floor(t)
    ki = i - ti - (1.0 if t - ti != 0.0 else 0.0)
    return np.isfinite(t) and ki - (h - 1) >= 0.0 and ki + h <= n_data - 1.0


@nb.njit(cache=True, boundscheck=False, error_model="numpy")
def valid_bounds(tau: np.ndarray, n_data: int, h: int) -> tuple:
    """(first, last, count) of the samples i whose stencil (2h points around i - tau[i]) lies
    inside 0 … n_data-1 (``_valid_mask``'s condition); (-1, -1, 0) if none."""
    n = tau.shape[0]
    count = 0
    for i in range(n):
        count += _stencil_inside(tau[i], i, n_data, h)
    if count == 0:
        return -1, -1, 0
    first = 0
    while not _stencil_inside(tau[first], first, n_data, h):
        first += 1
    last = n - 1
    while not _stencil_inside(tau[last], last, n_data, h):
        last -= 1
    return first, last, count
