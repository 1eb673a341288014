r"""Numba kernels of the fused evaluation: every chain of a combination in one pass per output block.

For an output block of ``L`` samples whose stencil index :math:`k_i = i - \lfloor\tau_i\rfloor - 1`
has the same offset :math:`k_i - i` throughout (the integer shift of a slowly varying delay
changes a few times a day), the 2h-point stencils of the block are one contiguous window of
``L + 2h - 1`` input samples, and every step runs along the samples ``i`` of the block
(vectorised by the compiler, no reordering of any sum):

.. math::
   p_i = (p^{(0)}_i p^{(1)}_i)(p^{(2)}_i p^{(3)}_i),\quad
   p^{(r)}_i = \prod_{j \equiv r \ (4)} (\epsilon_i - l_j),\qquad
   w_{ji} = \frac{p_i\, c_j}{\epsilon_i - l_j},\qquad
   v_i = \sum_{r=0}^{7}{}^{\!\prime}\ \sum_{j \equiv r\ (8)} w_{ji}\,(x_{k_i - h + 1 + j} - x_{k_i}),

with the eight partial sums combined pairwise, :math:`((s_0+s_1)+(s_2+s_3))+((s_4+s_5)+(s_6+s_7))`,
and each interpolated value :math:`c\,x_{k_i} + c\,v_i` added to the block's sum with TwoSum
compensation, chain after chain in the plan's order.  These are, sample by sample, the
operations of :func:`tqpipe.tdi.kernels._accumulate` (and of ``_combine2`` for chains
that several measurements meet), so the result has the same bits; only the order of the
loops differs.  A block where the offset changes, or where some :math:`\epsilon_i = 0`
(a sample exactly on a node), is done sample by sample with those kernels' own code.

Strict IEEE (no fastmath), as the other kernels: the bits do not depend on whether the
kernel was freshly compiled or loaded from the cache, nor on how blocks go to threads.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence

import numba as nb
import numpy as np
from numba import types
from numba.extending import intrinsic

from .kernels import _denominators, _split, _weights_fast

log = logging.getLogger(__name__)

BLOCK = 128  # output samples per block: the weights (2h x BLOCK) and the sums stay in L1/L2


@intrinsic
def _as_pointer(typingctx, address):
    """float64 pointer from an integer address (``ndarray.__array_interface__["data"][0]``)."""
    sig = types.CPointer(types.float64)(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))

    return sig, codegen


@nb.njit(cache=True, inline="always")
def _row(addresses: np.ndarray, k: int, b: int, n: int) -> np.ndarray:
    """Row b of series k: the series are (B, n) C-contiguous float64 arrays passed by address
    (any number of them under one compiled signature, without copying them into one array)."""
    return nb.carray(_as_pointer(addresses[k] + 8 * n * b), (n,))


@nb.njit(cache=True, boundscheck=False, error_model="numpy")
def _block_split(tau: np.ndarray, nn0: int, L: int, eps: np.ndarray) -> tuple:
    """eps[i] of samples nn0 + i; returns (offset k_i - i, True) if the block is regular
    (one offset, no eps = 0), else (0, False)."""
    t0 = np.floor(tau[nn0])
    regular = True
    for i in range(L):
        t = tau[nn0 + i]
        ti = np.floor(t)
        tf = t - ti
        eps[i] = 1.0 - tf
        if tf == 0.0 or ti != t0:
            regular = False
    return -int(t0) - 1, regular


@nb.njit(cache=True, boundscheck=False)
def _block_add(v: np.ndarray, c0: int, cf: float, vals: np.ndarray, L: int, out: np.ndarray,
               comp: np.ndarray) -> None:
    """out += cf * v[c0 + i] (TwoSum, error to comp) and comp += cf * vals[i], as ``_accumulate``."""
    for i in range(L):
        big = cf * v[c0 + i]
        o = out[i]
        s_ = o + big
        bp = s_ - o
        comp[i] += ((o - (s_ - bp)) + (big - bp)) + cf * vals[i]
        out[i] = s_


@nb.njit(cache=True, boundscheck=False)
def _block_identity(x: np.ndarray, c0: int, cf: float, L: int, out: np.ndarray, comp: np.ndarray) -> None:
    """out += cf * x[c0 + i] with TwoSum, as ``_add_identity``."""
    for i in range(L):
        big = cf * x[c0 + i]
        o = out[i]
        s_ = o + big
        bp = s_ - o
        comp[i] += (o - (s_ - bp)) + (big - bp)
        out[i] = s_


@nb.njit(cache=True, boundscheck=False)
def _block_combine(series: np.ndarray, n: int, sidx: np.ndarray, coef: np.ndarray, t0: int, t1: int, b: int,
                   w0: int, nw: int, hi: np.ndarray, lo: np.ndarray) -> None:
    """hi, lo over input samples w0 … w0+nw-1: the TwoSum combination of ``_combine2``, from zero."""
    for k in range(nw):
        hi[k] = 0.0
        lo[k] = 0.0
    for t in range(t0, t1):
        x = _row(series, sidx[t], b, n)
        c = coef[t]
        for k in range(nw):
            y = c * x[w0 + k]
            hh = hi[k]
            s_ = hh + y
            bp = s_ - hh
            lo[k] += (hh - (s_ - bp)) + (y - bp)
            hi[k] = s_


@nb.njit(cache=True, boundscheck=False)
def _sample_chain(series: np.ndarray, n: int, sidx: np.ndarray, coef: np.ndarray, t0: int, t1: int, b: int,
                  tau: np.ndarray, nn: int, h: int, invden: np.ndarray, w: np.ndarray, s: np.ndarray) -> tuple:
    """One sample of one chain the way ``_combine`` + ``_accumulate`` do it: the (big, val)
    pairs of its one or two series (hi, lo), val already scaled by the coefficient; returns
    (n_series, big0, val0, big1, val1).  ``w`` (2h) and ``s`` (8) are scratch."""
    ki, eps = _split(nn, tau[nn])
    exact = eps == 0.0
    if not exact:
        _weights_fast(eps, h, invden, w)
    nt = 2 * h
    n8 = nt - nt % 8
    base = ki - (h - 1)
    single = t1 - t0 == 1
    ns = 1 if single else 2
    big0 = val0 = big1 = val1 = 0.0
    for c in range(ns):
        for r in range(8):
            s[r] = 0.0
        ref = 0.0
        for jj in range(-1, nt):  # jj = -1: the reference x[ki]
            k = ki if jj < 0 else base + jj
            if single:
                xv = _row(series, sidx[t0], b, n)[k]
            else:
                hh = 0.0
                ll = 0.0
                for t in range(t0, t1):
                    y = coef[t] * _row(series, sidx[t], b, n)[k]
                    s_ = hh + y
                    bp = s_ - hh
                    ll += (hh - (s_ - bp)) + (y - bp)
                    hh = s_
                xv = hh if c == 0 else ll
            if jj < 0:
                ref = xv
            elif not exact:
                s[jj % 8 if jj < n8 else 0] += w[jj] * (xv - ref)
        cf = coef[t0] if single else 1.0
        dot = 0.0 if exact else ((s[0] + s[1]) + (s[2] + s[3])) + ((s[4] + s[5]) + (s[6] + s[7]))
        if c == 0:
            big0 = cf * ref
            val0 = cf * dot
        else:
            big1 = cf * ref
            val1 = cf * dot
    return ns, big0, val0, big1, val1


@nb.njit(cache=True, boundscheck=False)
def _twosum_add(out: np.ndarray, comp: np.ndarray, i: int, big: float, val: float) -> None:
    o = out[i]
    s_ = o + big
    bp = s_ - o
    comp[i] += ((o - (s_ - bp)) + (big - bp)) + val
    out[i] = s_

# The stencil loops below are inlined into :func:`_block`, compiled for h = 16 and h = 21
# as constants (orders 31 and 41, :data:`_PASSES`) and for any h: with a constant h the
# compiler unrolls the loop over j and vectorises the loop over the samples of the block
# -- without reordering any sum.

@nb.njit(cache=True, boundscheck=False, error_model="numpy", inline="always")
def _stencil_product(e: float, h: int) -> float:
    """prod_j (e - l_j) over the 2h nodes l_j = j - (h - 1), in four interleaved partial products."""
    nt = 2 * h
    n4 = nt - nt % 4
    p0 = p1 = p2 = p3 = 1.0
    for j in range(0, n4, 4):
        p0 *= e - (j - (h - 1))
        p1 *= e - (j + 1 - (h - 1))
        p2 *= e - (j + 2 - (h - 1))
        p3 *= e - (j + 3 - (h - 1))
    for j in range(n4, nt):
        p0 *= e - (j - (h - 1))
    return (p0 * p1) * (p2 * p3)


@nb.njit(cache=True, boundscheck=False, error_model="numpy", inline="always")
def _weights(eps: np.ndarray, L: int, invden: np.ndarray, P: np.ndarray, W: np.ndarray, h: int) -> None:
    """W[j, i] = (p_i c_j) / (eps_i - l_j), the product p_i as in ``_weights_fast``."""
    nt = 2 * h
    for i in range(L):
        P[i] = _stencil_product(eps[i], h)
    for j in range(nt):
        cj = invden[j]
        lj = j - (h - 1)
        for i in range(L):
            W[j, i] = P[i] * cj / (eps[i] - lj)


@nb.njit(cache=True, boundscheck=False, error_model="numpy", inline="always")
def _dot(v: np.ndarray, v0: int, L: int, W: np.ndarray, vals: np.ndarray, h: int) -> None:
    """vals[i] = sum_j W[j, i] (v[v0 + i + j] - v[v0 + i + h - 1]) in the eight partial sums of ``_dots``."""
    nt = 2 * h
    n8 = nt - nt % 8
    for i in range(L):
        q = v0 + i
        ref = v[q + h - 1]
        s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = 0.0
        for j in range(0, n8, 8):
            s0 += W[j, i] * (v[q + j] - ref)
            s1 += W[j + 1, i] * (v[q + j + 1] - ref)
            s2 += W[j + 2, i] * (v[q + j + 2] - ref)
            s3 += W[j + 3, i] * (v[q + j + 3] - ref)
            s4 += W[j + 4, i] * (v[q + j + 4] - ref)
            s5 += W[j + 5, i] * (v[q + j + 5] - ref)
            s6 += W[j + 6, i] * (v[q + j + 6] - ref)
            s7 += W[j + 7, i] * (v[q + j + 7] - ref)
        for j in range(n8, nt):
            s0 += W[j, i] * (v[q + j] - ref)
        vals[i] = ((s0 + s1) + (s2 + s3)) + ((s4 + s5) + (s6 + s7))


@nb.njit(cache=True, boundscheck=False, error_model="numpy", inline="always")
def _wdot(eps: np.ndarray, L: int, invden: np.ndarray, v: np.ndarray, v0: int, vals: np.ndarray, h: int) -> None:
    """:func:`_weights` and :func:`_dot` in one loop (one series: no weights stored)."""
    nt = 2 * h
    n8 = nt - nt % 8
    for i in range(L):
        e = eps[i]
        p = _stencil_product(e, h)
        q = v0 + i
        ref = v[q + h - 1]
        s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = 0.0
        for j in range(0, n8, 8):
            s0 += p * invden[j] / (e - (j - (h - 1))) * (v[q + j] - ref)
            s1 += p * invden[j + 1] / (e - (j + 1 - (h - 1))) * (v[q + j + 1] - ref)
            s2 += p * invden[j + 2] / (e - (j + 2 - (h - 1))) * (v[q + j + 2] - ref)
            s3 += p * invden[j + 3] / (e - (j + 3 - (h - 1))) * (v[q + j + 3] - ref)
            s4 += p * invden[j + 4] / (e - (j + 4 - (h - 1))) * (v[q + j + 4] - ref)
            s5 += p * invden[j + 5] / (e - (j + 5 - (h - 1))) * (v[q + j + 5] - ref)
            s6 += p * invden[j + 6] / (e - (j + 6 - (h - 1))) * (v[q + j + 6] - ref)
            s7 += p * invden[j + 7] / (e - (j + 7 - (h - 1))) * (v[q + j + 7] - ref)
        for j in range(n8, nt):
            s0 += p * invden[j] / (e - (j - (h - 1))) * (v[q + j] - ref)
        vals[i] = ((s0 + s1) + (s2 + s3)) + ((s4 + s5) + (s6 + s7))



@nb.njit(cache=True, boundscheck=False, error_model="numpy", inline="always")
def _wdot_keep(eps: np.ndarray, L: int, invden: np.ndarray, v: np.ndarray, v0: int, vals: np.ndarray, W: np.ndarray,
               h: int) -> None:
    """:func:`_wdot`, keeping the weights in W for a second series (the divisions overlap the sums)."""
    nt = 2 * h
    n8 = nt - nt % 8
    for i in range(L):
        e = eps[i]
        p = _stencil_product(e, h)
        q = v0 + i
        ref = v[q + h - 1]
        s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = 0.0
        for j in range(0, n8, 8):
            w = p * invden[j] / (e - (j - (h - 1)))
            W[j, i] = w
            s0 += w * (v[q + j] - ref)
            w = p * invden[j + 1] / (e - (j + 1 - (h - 1)))
            W[j + 1, i] = w
            s1 += w * (v[q + j + 1] - ref)
            w = p * invden[j + 2] / (e - (j + 2 - (h - 1)))
            W[j + 2, i] = w
            s2 += w * (v[q + j + 2] - ref)
            w = p * invden[j + 3] / (e - (j + 3 - (h - 1)))
            W[j + 3, i] = w
            s3 += w * (v[q + j + 3] - ref)
            w = p * invden[j + 4] / (e - (j + 4 - (h - 1)))
            W[j + 4, i] = w
            s4 += w * (v[q + j + 4] - ref)
            w = p * invden[j + 5] / (e - (j + 5 - (h - 1)))
            W[j + 5, i] = w
            s5 += w * (v[q + j + 5] - ref)
            w = p * invden[j + 6] / (e - (j + 6 - (h - 1)))
            W[j + 6, i] = w
            s6 += w * (v[q + j + 6] - ref)
            w = p * invden[j + 7] / (e - (j + 7 - (h - 1)))
            W[j + 7, i] = w
            s7 += w * (v[q + j + 7] - ref)
        for j in range(n8, nt):
            w = p * invden[j] / (e - (j - (h - 1)))
            W[j, i] = w
            s0 += w * (v[q + j] - ref)
        vals[i] = ((s0 + s1) + (s2 + s3)) + ((s4 + s5) + (s6 + s7))

@nb.njit(cache=True, boundscheck=False, error_model="numpy")
def _block(series: np.ndarray, tau: np.ndarray, crow: np.ndarray, ptr: np.ndarray, sidx: np.ndarray, coef: np.ndarray,
           start: int, i0: int, L: int, invden: np.ndarray, out: np.ndarray, h: int) -> None:
    """Output samples i0 … i0+L-1 of :func:`fused_pass` (every chain, then sum + compensation)."""
    B = out.shape[0]
    n = tau.shape[1]
    nt = 2 * h
    eps = np.empty(BLOCK)
    P = np.empty(BLOCK)
    W = np.empty((nt, BLOCK))
    vals = np.empty(BLOCK)
    hi = np.empty(BLOCK + nt)
    lo = np.empty(BLOCK + nt)
    w = np.empty(nt)
    s8 = np.empty(8)
    o = np.zeros((B, BLOCK))
    cp = np.zeros((B, BLOCK))
    for c in range(ptr.shape[0] - 1):
        t0 = ptr[c]
        t1 = ptr[c + 1]
        if t0 == t1:
            continue
        if crow[c] < 0:
            for t in range(t0, t1):
                for b in range(B):
                    _block_identity(_row(series, sidx[t], b, n), start + i0, coef[t], L, o[b], cp[b])
            continue
        off, regular = _block_split(tau[crow[c]], start + i0, L, eps)
        if not regular:
            for i in range(L):
                for b in range(B):
                    ns, b0, v0, b1, v1 = _sample_chain(series, n, sidx, coef, t0, t1, b, tau[crow[c]], start + i0 + i,
                                                       h, invden, w, s8)
                    _twosum_add(o[b], cp[b], i, b0, v0)
                    if ns == 2:
                        _twosum_add(o[b], cp[b], i, b1, v1)
            continue
        w0 = start + i0 + off - (h - 1)
        single = t1 - t0 == 1
        if single and B == 1:
            v = _row(series, sidx[t0], 0, n)
            _wdot(eps, L, invden, v, w0, vals, h)
            _block_add(v, w0 + h - 1, coef[t0], vals, L, o[0], cp[0])
            continue
        if B == 1:  # hi and lo of a combination: one pass makes the weights, the second reuses them
            _block_combine(series, n, sidx, coef, t0, t1, 0, w0, L + nt - 1, hi, lo)
            _wdot_keep(eps, L, invden, hi, 0, vals, W, h)
            _block_add(hi, h - 1, 1.0, vals, L, o[0], cp[0])
            _dot(lo, 0, L, W, vals, h)
            _block_add(lo, h - 1, 1.0, vals, L, o[0], cp[0])
            continue
        _weights(eps, L, invden, P, W, h)
        for b in range(B):
            if single:
                v = _row(series, sidx[t0], b, n)
                _dot(v, w0, L, W, vals, h)
                _block_add(v, w0 + h - 1, coef[t0], vals, L, o[b], cp[b])
            else:
                _block_combine(series, n, sidx, coef, t0, t1, b, w0, L + nt - 1, hi, lo)
                _dot(hi, 0, L, W, vals, h)
                _block_add(hi, h - 1, 1.0, vals, L, o[b], cp[b])
                _dot(lo, 0, L, W, vals, h)
                _block_add(lo, h - 1, 1.0, vals, L, o[b], cp[b])
    for b in range(B):
        for i in range(L):
            out[b, i0 + i] = o[b, i] + cp[b, i]


def _passes(H: int) -> tuple:
    """Serial and parallel fused passes (see :func:`fused_apply`), the blocks spread over
    numba's threads in the second. H > 0: the stencil half-width a compile-time constant (the
    argument h is then ignored); H = 0: any h, from the argument. Each is compiled on first
    use and cached on disk under its own key."""

    @nb.njit(cache=True, boundscheck=False, error_model="numpy")
    def _serial(series, tau, crow, ptr, sidx, coef, start, h, out):
        hh = H if H > 0 else h  # folded by the compiler: a constant for H > 0
        invden = _denominators(hh)
        for blk in range((out.shape[1] + BLOCK - 1) // BLOCK):
            i0 = blk * BLOCK
            _block(series, tau, crow, ptr, sidx, coef, start, i0, min(BLOCK, out.shape[1] - i0), invden, out, hh)

    @nb.njit(cache=True, boundscheck=False, error_model="numpy", parallel=True)
    def _parallel(series, tau, crow, ptr, sidx, coef, start, h, out):
        hh = H if H > 0 else h
        invden = _denominators(hh)
        for blk in nb.prange((out.shape[1] + BLOCK - 1) // BLOCK):
            i0 = blk * BLOCK
            _block(series, tau, crow, ptr, sidx, coef, start, i0, min(BLOCK, out.shape[1] - i0), invden, out, hh)

    return _serial, _parallel


# h = 16: order 31, the default of the functions; h = 21: order 41, the pipeline's (tdi.order)
_PASSES = {H: _passes(H) for H in (16, 21)}
_GENERIC = _passes(0)


def threads() -> int:
    """Threads of the fused, rows and nesting passes: ``TQPIPE_TDI_THREADS`` (default 1), at
    most numba's ``NUMBA_NUM_THREADS``.  One by default: on the shared 2-core machine, with
    other jobs running, the two-thread passes were slower than one (X2 over a day 0.34 s
    against 0.27 s, docs/performance.md), and a pipeline job has one core.  The bits do
    not depend on it (the blocks are independent)."""
    value = os.environ.get("TQPIPE_TDI_THREADS", "").strip()
    wanted = int(value) if value.isdigit() and int(value) > 0 else 1
    return min(wanted, nb.config.NUMBA_NUM_THREADS)


def fused_apply(tau_rows: np.ndarray, rows: Sequence[int], terms: Sequence[Sequence[tuple[np.ndarray, float]]],
                start: int, n_valid: int, h: int, batch: int) -> np.ndarray:
    r"""Every chain's terms through the fused pass: (batch, n_valid).

    ``terms[c]`` lists the ``(signal (batch, n), coefficient)`` pairs of chain c, whose
    total shift is ``tau_rows[rows[c]]`` (``rows[c] = -1``: the identity).  Output sample i
    is :math:`\sum_c \sum_t a_t\,(\Pi_c x_t)(\mathrm{start} + i)`, summed as
    :meth:`tqpipe.tdi.delays.ChainPlan.apply` always has (chains in order, TwoSum).
    """
    n = tau_rows.shape[1]
    arrays: list[np.ndarray] = []
    index: dict[int, int] = {}
    ptr, sidx, coef = [0], [], []
    for chain_terms in terms:
        for x, c in chain_terms:
            if id(x) not in index:
                a = np.ascontiguousarray(x, dtype=float)
                if a.shape != (batch, n):
                    raise ValueError(f"signal shaped {a.shape}, expected ({batch}, {n})")
                index[id(x)] = len(arrays)
                arrays.append(a)
            sidx.append(index[id(x)])
            coef.append(float(c))
        ptr.append(len(sidx))
    addresses = np.array([a.__array_interface__["data"][0] for a in arrays], dtype=np.int64)
    out = np.empty((batch, n_valid))
    nthreads = threads()
    log.debug("fused pass: %d chains, %d terms, %d series x %d rows, %d samples, %d thread(s)",
              len(terms), len(sidx), len(arrays), batch, n_valid, nthreads)
    kernel = _PASSES.get(int(h), _GENERIC)[1 if nthreads > 1 else 0]
    kernel(addresses, tau_rows, np.asarray(rows, dtype=np.int64), np.asarray(ptr, dtype=np.int64),
           np.asarray(sidx, dtype=np.int64), np.asarray(coef, dtype=float), int(start), int(h), out)
    del arrays  # the kernel read them by address: kept alive until here
    return out
