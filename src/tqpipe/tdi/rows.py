r"""Numba kernels of the regressors' pass: blocks of rows through their chains, by blocks of samples.

Block k holds the ``width`` rows of one (width, n) array; each of its chains adds
:math:`a_k\,\hat x_b(i - \tau_i)` to output rows ``dst[k] … dst[k] + width - 1``, with the plain
Lagrange sum (no compensation: regressors are small, slowly varying signals)

.. math::  \hat x_b(u_i) = \sum_{j=0}^{2h-1} w_j(\epsilon_i)\, x_{b,\,k_i - h + 1 + j}

taken in j order, the weights as in :func:`tqpipe.tdi.kernels._weights_fast`.  These are,
sample by sample, the operations of ``_shift_rows`` and ``_copy_rows`` (chains in the plan's
order, blocks in their order), so the result has the same bits.  For an output block of
samples with one integer shift and no sample on a node, the weights are formed once per
sample (:func:`tqpipe.tdi.fused._weights`) and the sums loop over the taps outside and the
samples inside, so the inner loop vectorises and each sample still adds its taps in j order;
other blocks are done sample by sample.  The rows are read in place (row-major, by
address): no transposed copy.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .fused import BLOCK, _as_pointer, _block_split, _row, _weights, threads
from .kernels import _denominators, _split, _weights_fast


@nb.njit(cache=True, inline="always")
def _orow(rows: np.ndarray, r: int, n: int) -> np.ndarray:
    """Output row r, (n,) float64 at the address ``rows[r]``: the output rows may lie in any
    C-contiguous arrays (one per angle set, each freed on its own)."""
    return nb.carray(_as_pointer(rows[r]), (n,))


@nb.njit(cache=True, boundscheck=False, error_model="numpy", inline="always")
def _stencil(x: np.ndarray, ki: int, e: float, w: np.ndarray, h: int) -> float:
    """x at stencil index ki and fraction e: the node itself for e = 0, else the weights' sum in j order."""
    if e == 0.0:
        return x[ki]
    acc = 0.0
    for j in range(2 * h):
        acc += w[j] * x[ki - (h - 1) + j]
    return acc


@nb.njit(cache=True, boundscheck=False, error_model="numpy", inline="always")
def _row_sums(x: np.ndarray, w0: int, L: int, W: np.ndarray, cf: float, out: np.ndarray, i0: int, h: int,
              acc: np.ndarray) -> None:
    """out[i0 + i] += cf * sum_j W[j, i] x[w0 + i + j], the sum from 0 in j order.

    The taps are the outer loop and the samples the inner one: each sample's sum still adds
    its terms in j order (the same bits), and the inner loop has no carried dependency, so it
    vectorises (a sum per sample in the inner loop waits on each add's latency)."""
    for i in range(L):
        acc[0, i] = 0.0
    for j in range(2 * h):
        q = w0 + j
        for i in range(L):
            acc[0, i] += W[j, i] * x[q + i]
    for i in range(L):
        out[i0 + i] += cf * acc[0, i]


@nb.njit(cache=True, boundscheck=False, error_model="numpy", inline="always")
def _tap_sums4(x0: np.ndarray, x1: np.ndarray, x2: np.ndarray, x3: np.ndarray, w0: int, L: int, W: np.ndarray,
               h: int, acc: np.ndarray) -> None:
    """acc[r, i] = sum_j W[j, i] x_r[w0 + i + j] from 0 in j order for four rows, the taps
    outside and the samples inside (as :func:`_row_sums`)."""
    for i in range(L):
        acc[0, i] = 0.0
        acc[1, i] = 0.0
        acc[2, i] = 0.0
        acc[3, i] = 0.0
    for j in range(2 * h):
        q = w0 + j
        for i in range(L):
            wj = W[j, i]
            acc[0, i] += wj * x0[q + i]
            acc[1, i] += wj * x1[q + i]
            acc[2, i] += wj * x2[q + i]
            acc[3, i] += wj * x3[q + i]


@nb.njit(cache=True, boundscheck=False, error_model="numpy", inline="always")
def _row_sums4(x0: np.ndarray, x1: np.ndarray, x2: np.ndarray, x3: np.ndarray, w0: int, L: int, W: np.ndarray,
               cf: float, o0: np.ndarray, o1: np.ndarray, o2: np.ndarray, o3: np.ndarray, i0: int, h: int,
               acc: np.ndarray) -> None:
    """:func:`_row_sums` of four rows at once (one weight load for four products)."""
    _tap_sums4(x0, x1, x2, x3, w0, L, W, h, acc)
    for i in range(L):
        o0[i0 + i] += cf * acc[0, i]
        o1[i0 + i] += cf * acc[1, i]
        o2[i0 + i] += cf * acc[2, i]
        o3[i0 + i] += cf * acc[3, i]


@nb.njit(cache=True)
def _scratch(nt: int) -> tuple:
    """A block kernel's buffers: fractions, stencil products, the (nt, BLOCK) weights, one
    sample's weights and four rows' tap sums."""
    return np.empty(BLOCK), np.empty(BLOCK), np.empty((nt, BLOCK)), np.empty(nt), np.empty((4, BLOCK))


@nb.njit(cache=True, boundscheck=False, error_model="numpy")
def _rows_block(series: np.ndarray, tau: np.ndarray, crow: np.ndarray, ptr: np.ndarray, bsrc: np.ndarray,
                bcoef: np.ndarray, bdst: np.ndarray, width: int, start: int, i0: int, L: int, invden: np.ndarray,
                out: np.ndarray, ncols: int, h: int) -> None:
    """Output samples i0 … i0+L-1 of :func:`rows_pass` (``out``: the output rows' addresses)."""
    n = tau.shape[1]
    nt = 2 * h
    eps, P, W, w, sums = _scratch(nt)
    for c in range(ptr.shape[0] - 1):
        k0 = ptr[c]
        k1 = ptr[c + 1]
        if crow[c] < 0:  # identity: exact copies
            for k in range(k0, k1):
                for b in range(width):
                    x = _row(series, bsrc[k], b, n)
                    o = _orow(out, bdst[k] + b, ncols)
                    for i in range(L):
                        o[i0 + i] += bcoef[k] * x[start + i0 + i]
            continue
        t = tau[crow[c]]
        off, regular = _block_split(t, start + i0, L, eps)
        if regular:
            _weights(eps, L, invden, P, W, h)
            w0 = start + i0 + off - (h - 1)
            for k in range(k0, k1):
                d = bdst[k]
                b4 = width - width % 4
                for b in range(0, b4, 4):
                    _row_sums4(_row(series, bsrc[k], b, n), _row(series, bsrc[k], b + 1, n),
                               _row(series, bsrc[k], b + 2, n), _row(series, bsrc[k], b + 3, n), w0, L, W, bcoef[k],
                               _orow(out, d + b, ncols), _orow(out, d + b + 1, ncols), _orow(out, d + b + 2, ncols),
                               _orow(out, d + b + 3, ncols), i0, h, sums)
                for b in range(b4, width):
                    _row_sums(_row(series, bsrc[k], b, n), w0, L, W, bcoef[k], _orow(out, d + b, ncols), i0, h, sums)
            continue
        for i in range(L):
            ki, e = _split(start + i0 + i, t[start + i0 + i])
            if e != 0.0:
                _weights_fast(e, h, invden, w)
            for k in range(k0, k1):
                for b in range(width):
                    _orow(out, bdst[k] + b, ncols)[i0 + i] += bcoef[k] * _stencil(_row(series, bsrc[k], b, n), ki, e, w,
                                                                                     h)


@nb.njit(cache=True, boundscheck=False, error_model="numpy", inline="always")
def _emit(acc: np.ndarray, cf: float, fac: np.ndarray, out: np.ndarray, ncols: int, d: int, const: int, drift: int,
          i0: int, L: int) -> None:
    """A shifted row's sums into its output rows: ``cf * acc`` to row d + const and
    ``cf * (fac * acc)`` to row d + drift (a negative offset: none)."""
    if const >= 0 and drift >= 0:  # one sweep for both
        oc = _orow(out, d + const, ncols)
        od = _orow(out, d + drift, ncols)
        for i in range(L):
            oc[i0 + i] += cf * acc[i]
            od[i0 + i] += cf * (fac[i] * acc[i])
    elif const >= 0:
        oc = _orow(out, d + const, ncols)
        for i in range(L):
            oc[i0 + i] += cf * acc[i]
    elif drift >= 0:
        od = _orow(out, d + drift, ncols)
        for i in range(L):
            od[i0 + i] += cf * (fac[i] * acc[i])


@nb.njit(cache=True, boundscheck=False, error_model="numpy")
def _drift_block(series: np.ndarray, tau: np.ndarray, crow: np.ndarray, ptr: np.ndarray, bsrc: np.ndarray,
                 bcoef: np.ndarray, bdst: np.ndarray, width: int, start: int, i0: int, L: int, invden: np.ndarray,
                 out: np.ndarray, ncols: int, h: int, dt: np.ndarray, const: np.ndarray, drift: np.ndarray,
                 inv_fs: float) -> None:
    r"""Output samples i0 … i0+L-1 of :func:`rows_pass` with ``drift``: the sums of
    :func:`_rows_block` (the same per-sample operations), each to its constant row and, times
    :math:`t - t_0 - \tau_c`, to its drift row."""
    n = tau.shape[1]
    nt = 2 * h
    eps, P, W, w, sums = _scratch(nt)
    fac = np.empty(BLOCK)
    for c in range(ptr.shape[0] - 1):
        k0 = ptr[c]
        k1 = ptr[c + 1]
        if crow[c] < 0:  # identity: exact copies, no shift
            for i in range(L):
                fac[i] = dt[start + i0 + i]
            for k in range(k0, k1):
                for b in range(width):
                    x = _row(series, bsrc[k], b, n)
                    for i in range(L):
                        sums[0, i] = x[start + i0 + i]
                    _emit(sums[0], bcoef[k], fac, out, ncols, bdst[k], const[b], drift[b], i0, L)
            continue
        t = tau[crow[c]]
        for i in range(L):  # the drift factor of the delayed sample: dt at t_i - tau_c(t_i)
            fac[i] = dt[start + i0 + i] - t[start + i0 + i] * inv_fs
        off, regular = _block_split(t, start + i0, L, eps)
        if regular:
            _weights(eps, L, invden, P, W, h)
            w0 = start + i0 + off - (h - 1)
            # every row of the chain's blocks shares its weights: four at a time, across blocks
            total = (k1 - k0) * width
            for r0 in range(0, total, 4):
                last = total - 1  # a short last group repeats its last row (its sums unused)
                r1, r2, r3 = min(r0 + 1, last), min(r0 + 2, last), min(r0 + 3, last)
                _tap_sums4(_row(series, bsrc[k0 + r0 // width], r0 % width, n),
                           _row(series, bsrc[k0 + r1 // width], r1 % width, n),
                           _row(series, bsrc[k0 + r2 // width], r2 % width, n),
                           _row(series, bsrc[k0 + r3 // width], r3 % width, n), w0, L, W, h, sums)
                for q in range(min(4, total - r0)):
                    k = k0 + (r0 + q) // width
                    b = (r0 + q) % width
                    _emit(sums[q], bcoef[k], fac, out, ncols, bdst[k], const[b], drift[b], i0, L)
            continue
        for i in range(L):
            ki, e = _split(start + i0 + i, t[start + i0 + i])
            if e != 0.0:
                _weights_fast(e, h, invden, w)
            for k in range(k0, k1):
                for b in range(width):
                    acc = _stencil(_row(series, bsrc[k], b, n), ki, e, w, h)
                    if const[b] >= 0:
                        _orow(out, bdst[k] + const[b], ncols)[i0 + i] += bcoef[k] * acc
                    if drift[b] >= 0:
                        _orow(out, bdst[k] + drift[b], ncols)[i0 + i] += bcoef[k] * (fac[i] * acc)


def _drift_passes(H: int) -> tuple:
    """:func:`_passes` with drift rows (:func:`_drift_block`)."""

    @nb.njit(cache=True, boundscheck=False, error_model="numpy")
    def _serial(series, tau, crow, ptr, bsrc, bcoef, bdst, width, start, h, out, ncols, dt, const, drift, inv_fs):
        hh = H if H > 0 else h
        invden = _denominators(hh)
        for blk in range((ncols + BLOCK - 1) // BLOCK):
            i0 = blk * BLOCK
            _drift_block(series, tau, crow, ptr, bsrc, bcoef, bdst, width, start, i0, min(BLOCK, ncols - i0),
                         invden, out, ncols, hh, dt, const, drift, inv_fs)

    @nb.njit(cache=True, boundscheck=False, error_model="numpy", parallel=True)
    def _parallel(series, tau, crow, ptr, bsrc, bcoef, bdst, width, start, h, out, ncols, dt, const, drift, inv_fs):
        hh = H if H > 0 else h
        invden = _denominators(hh)
        for blk in nb.prange((ncols + BLOCK - 1) // BLOCK):
            i0 = blk * BLOCK
            _drift_block(series, tau, crow, ptr, bsrc, bcoef, bdst, width, start, i0, min(BLOCK, ncols - i0),
                         invden, out, ncols, hh, dt, const, drift, inv_fs)

    return _serial, _parallel


def _passes(H: int) -> tuple:
    """Serial and parallel rows passes (see :func:`rows_pass`), the blocks spread over numba's
    threads in the second. H > 0: the stencil half-width a compile-time constant (the argument
    h is then ignored); H = 0: any h, from the argument. Each compiled on first use."""

    @nb.njit(cache=True, boundscheck=False, error_model="numpy")
    def _serial(series, tau, crow, ptr, bsrc, bcoef, bdst, width, start, h, out, ncols):
        hh = H if H > 0 else h  # folded by the compiler: a constant for H > 0
        invden = _denominators(hh)
        for blk in range((ncols + BLOCK - 1) // BLOCK):
            i0 = blk * BLOCK
            _rows_block(series, tau, crow, ptr, bsrc, bcoef, bdst, width, start, i0, min(BLOCK, ncols - i0),
                        invden, out, ncols, hh)

    @nb.njit(cache=True, boundscheck=False, error_model="numpy", parallel=True)
    def _parallel(series, tau, crow, ptr, bsrc, bcoef, bdst, width, start, h, out, ncols):
        hh = H if H > 0 else h
        invden = _denominators(hh)
        for blk in nb.prange((ncols + BLOCK - 1) // BLOCK):
            i0 = blk * BLOCK
            _rows_block(series, tau, crow, ptr, bsrc, bcoef, bdst, width, start, i0, min(BLOCK, ncols - i0),
                        invden, out, ncols, hh)

    return _serial, _parallel


# h = 11: order 21, the regressors' (estimation.regressor_order); h = 16: order 31
_PASSES = {H: _passes(H) for H in (11, 16)}
_GENERIC = _passes(0)
_DRIFT_PASSES = {11: _drift_passes(11)}  # drift rows: the regressors' order only
_DRIFT_GENERIC = _drift_passes(0)


def rows_pass(tau_rows: np.ndarray, chains: list[tuple[int, list[tuple[int, float, int]]]],
              arrays: list[np.ndarray], width: int, valid: slice, outs: list[np.ndarray], h: int,
              drift: tuple[np.ndarray, np.ndarray, np.ndarray, float] | None = None) -> None:
    r"""Blocks of rows through their chains, on the valid samples.

    ``chains[c] = (row, blocks)``: ``blocks`` lists ``(array index, coefficient, output row)``
    for chain c, whose total shift is ``tau_rows[row]`` (-1: the identity); ``arrays`` are (width, n) C-contiguous
    float64 arrays.  Output row ``d + b`` gets :math:`\sum a\,(\Pi_c x_b)(\mathrm{start} + i)` for
    the samples ``valid`` (start … stop-1) of the input grid, added to the zeroed (rows, stop -
    start) arrays ``outs`` (:func:`split_outputs`), whose rows are the output rows in order:
    several separate arrays, each freed on its own, get the bits of one.

    ``drift = (dt, const, drift_rows, fs)``: row b instead adds :math:`a\,\Pi_c x_b` to output
    row ``d + const[b]`` and :math:`a\,(dt - \tau_c/f_s)\,\Pi_c x_b` to row ``d + drift_rows[b]``
    (negative: none), ``dt`` (n,) on the input grid and :math:`\tau_c` the chain's shift in
    samples: the chain of the signal :math:`x\,dt` from that of x (``FilteredAngles``).
    """
    ptr, bsrc, bcoef, bdst = [0], [], [], []
    rows = [row for row, _ in chains]
    for _, chain_blocks in chains:
        for k, a, d in chain_blocks:
            bsrc.append(k)
            bcoef.append(float(a))
            bdst.append(d)
        ptr.append(len(bsrc))
    addresses = np.array([x.__array_interface__["data"][0] for x in arrays], dtype=np.int64)
    start = int(valid.start)
    ncols = int(valid.stop) - start
    if any(a.dtype != np.float64 or not a.flags.c_contiguous or a.shape[1:] != (ncols,) for a in outs):
        raise ValueError(f"outs must be C-contiguous float64 arrays of {ncols} samples, got "
                         f"{[(a.dtype, a.shape) for a in outs]}")
    plan = (addresses, tau_rows, np.asarray(rows, dtype=np.int64), np.asarray(ptr, dtype=np.int64),
            np.asarray(bsrc, dtype=np.int64), np.asarray(bcoef, dtype=float), np.asarray(bdst, dtype=np.int64),
            int(width), int(start), int(h), row_addresses(outs), ncols)
    parallel = 1 if threads() > 1 else 0
    if drift is None:
        _PASSES.get(int(h), _GENERIC)[parallel](*plan)
        return
    dt, const, drift_rows, fs = drift
    if np.shape(dt) != (tau_rows.shape[1],) or len(const) != width or len(drift_rows) != width:
        raise ValueError(f"drift: dt of {tau_rows.shape[1]} samples and {width} row offsets each, got "
                         f"{np.shape(dt)}, {len(const)} and {len(drift_rows)}")
    _DRIFT_PASSES.get(int(h), _DRIFT_GENERIC)[parallel](
        *plan, np.ascontiguousarray(dt, dtype=float), np.asarray(const, dtype=np.int64),
        np.asarray(drift_rows, dtype=np.int64), 1.0 / float(fs))


def split_outputs(n_out: int, ncols: int, split: int) -> list[np.ndarray]:
    """``split`` zeroed (n_out / split, ncols) arrays, allocated one by one."""
    if split < 1 or n_out % split:
        raise ValueError(f"split = {split} must be a positive divisor of the {n_out} output rows")
    return [np.zeros((n_out // split, ncols)) for _ in range(split)]


def row_addresses(outs: list[np.ndarray]) -> np.ndarray:
    """The address of every row of the C-contiguous float64 arrays ``outs``, in order (int64)."""
    return np.concatenate([a.__array_interface__["data"][0] + 8 * a.shape[1] * np.arange(a.shape[0], dtype=np.int64)
                           for a in outs])
