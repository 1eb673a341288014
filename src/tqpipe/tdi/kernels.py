"""Numba kernels of the fractional-delay engine: Lagrange weights, shifted sums, nested shifts, advancements.

Strict IEEE everywhere (no fastmath): the stored products must have the same bits whether a
kernel was freshly compiled or loaded from numba's cache, whatever the core count.
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True)
def _split(i: int, tau: float) -> tuple:
    """Stencil index k and fraction eps of u = i - tau without forming u.

    Forming ``i - tau`` for i ~ 1e5…1e6 would round eps to ~1e-11 samples (a 1e-12 s
    timing error, i.e. 1e-13 m on a laser phase of 100 m drifting at 0.01 m/s); splitting
    tau (small) into integer and fractional parts keeps eps exact to ~1e-16.
    """
    ti = np.floor(tau)
    tf = tau - ti  # exact (Sterbenz)
    if tf == 0.0:
        return i - int(ti), 0.0
    return i - int(ti) - 1, 1.0 - tf


@nb.njit(cache=True)
def _denominators(h: int) -> np.ndarray:
    n = 2 * h
    out = np.empty(n)
    for j in range(n):
        den = 1.0
        for m in range(1, j + 1):
            den *= m
        for m in range(1, n - j):
            den *= m
        if (n - 1 - j) % 2 == 1:
            den = -den
        out[j] = 1.0 / den
    return out


# error_model="numpy": plain IEEE division, no per-division zero check (which blocked
# vectorisation: 2.6x faster weights, bit-identical); eps = 0 never reaches this function.
# No fastmath: with reassociation/contraction the bits depended on whether the caller was
# freshly compiled or loaded from numba's cache (stored products must not depend on that).
@nb.njit(cache=True, error_model="numpy")
def _weights_fast(eps: float, h: int, invden: np.ndarray, w: np.ndarray) -> None:
    r"""Lagrange weights at ``eps`` in (0, 1): :math:`w_j = c_j \prod_l(\epsilon-l)/(\epsilon-l_j)`.

    Nodes l = -(h-1) … h; ``invden`` holds :math:`c_j = 1/\prod_{l
e j}(l_j-l)`.  The
    product and the divisions are independent across j (vectorisable); eps = 0 (exactly on
    a node) is handled by the callers.
    """
    n = 2 * h
    n4 = n - n % 4
    # the product in four interleaved partial products, combined pairwise: a fixed order
    # (strict IEEE) with four independent multiplication chains
    p0 = p1 = p2 = p3 = 1.0
    for j in range(0, n4, 4):
        e0 = eps - (j - (h - 1))
        e1 = eps - (j + 1 - (h - 1))
        e2 = eps - (j + 2 - (h - 1))
        e3 = eps - (j + 3 - (h - 1))
        w[j] = e0
        w[j + 1] = e1
        w[j + 2] = e2
        w[j + 3] = e3
        p0 *= e0
        p1 *= e1
        p2 *= e2
        p3 *= e3
    for j in range(n4, n):
        e = eps - (j - (h - 1))
        w[j] = e
        p0 *= e
    prod = (p0 * p1) * (p2 * p3)
    for j in range(n):
        w[j] = prod * invden[j] / w[j]


@nb.njit(cache=True)
def _interp_shift(y: np.ndarray, base: np.ndarray, shift: np.ndarray, h: int) -> np.ndarray:
    """Lagrange (2h points) interpolation of ``y`` at fractional indices base - shift.

    ``base`` integer indices, ``shift`` (samples, moderate size) kept separate for precision.
    NaN where ``shift`` is NaN or the stencil leaves ``y``.
    """
    n = y.shape[0]
    out = np.empty(shift.shape[0])
    invden = _denominators(h)
    w = np.empty(2 * h)
    for i in range(shift.shape[0]):
        si = shift[i]
        if not np.isfinite(si):
            out[i] = np.nan
            continue
        ki, eps = _split(base[i], si)
        if eps == 0.0:
            out[i] = y[ki] if 0 <= ki <= n - 1 else np.nan
            continue
        if ki - (h - 1) < 0 or ki + h > n - 1:
            out[i] = np.nan
            continue
        _weights_fast(eps, h, invden, w)
        ref = y[ki]
        acc = 0.0
        b0 = ki - (h - 1)
        for j in range(2 * h):
            acc += w[j] * (y[b0 + j] - ref)
        out[i] = ref + acc
    return out


@nb.njit(cache=True)
def _nest(tau: np.ndarray, shift: np.ndarray, h: int) -> np.ndarray:
    """tau_new[n] = tau[n] + shift(n - tau[n]) (all in samples)."""
    n = tau.shape[0]
    base = np.arange(n)
    s = _interp_shift(shift, base, tau, h)
    for i in range(n):
        s[i] += tau[i]
    return s


@nb.njit(cache=True)
def _valid_mask(tau: np.ndarray, n_data: int, h: int) -> np.ndarray:
    n = tau.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        t = tau[i]
        if not np.isfinite(t):
            continue
        ki, eps = _split(i, t)
        if ki - (h - 1) >= 0 and ki + h <= n_data - 1:
            out[i] = True
    return out


@nb.njit(cache=True, boundscheck=False)
def _dots(x: np.ndarray, c: int, base: int, ki: int, w: np.ndarray, vals: np.ndarray) -> None:
    """vals[b] = sum_j w_j (x[c, b, base + j] - x[c, b, ki]) for every row b.

    Strict IEEE (no fastmath): the summation order is written out -- eight partial sums
    over j mod 8, combined pairwise -- so the compiler may not reorder it and the bits are
    the same however the kernel was compiled (fresh or from the cache); eight independent
    chains recover part of the speed of the former reassociated reduction (measured: this
    kernel 1.6x slower than with fastmath, 2x slower with a single chain).
    """
    nt = w.shape[0]
    n8 = nt - nt % 8
    for b in range(x.shape[1]):
        ref = x[c, b, ki]
        seg = x[c, b, base:base + nt]  # non-negative loop index: no wraparound
        s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = 0.0
        for j in range(0, n8, 8):
            s0 += w[j] * (seg[j] - ref)
            s1 += w[j + 1] * (seg[j + 1] - ref)
            s2 += w[j + 2] * (seg[j + 2] - ref)
            s3 += w[j + 3] * (seg[j + 3] - ref)
            s4 += w[j + 4] * (seg[j + 4] - ref)
            s5 += w[j + 5] * (seg[j + 5] - ref)
            s6 += w[j + 6] * (seg[j + 6] - ref)
            s7 += w[j + 7] * (seg[j + 7] - ref)
        for j in range(n8, nt):
            s0 += w[j] * (seg[j] - ref)
        vals[b] = ((s0 + s1) + (s2 + s3)) + ((s4 + s5) + (s6 + s7))


@nb.njit(cache=True)
def _accumulate(x: np.ndarray, out: np.ndarray, comp: np.ndarray, coefs: np.ndarray, tau: np.ndarray,
                start: int, h: int) -> None:
    """out[b, i] += sum_c coefs[c] * (shifted x[c, b])(start + i), one weight set per sample.

    ``x`` is (C, B, n): C series sharing this chain (each with its own coefficient), B
    batch rows.  The weights are computed once per sample and reused for all C*B rows —
    the batch costs only the dot products.  Each interpolated value is formed as
    ``x_k + sum_j w_j (x_{k+j} - x_k)`` (exact for constants, small rounding for large
    slowly varying signals), and accumulated with TwoSum compensation (``comp``): the
    chains of a combination add values of ~100 m (laser phase) that cancel to ~1e-7 m.
    """
    C = x.shape[0]
    B = x.shape[1]
    m = out.shape[1]
    nt = 2 * h
    invden = _denominators(h)
    w = np.empty(nt)
    vals = np.empty(B)
    for i in range(m):
        nn = start + i
        ki, eps = _split(nn, tau[nn])
        exact = eps == 0.0
        if not exact:
            _weights_fast(eps, h, invden, w)
        base = ki - (h - 1)
        for c in range(C):
            cf = coefs[c]
            if exact:
                for b in range(B):
                    vals[b] = 0.0
            else:
                _dots(x, c, base, ki, w, vals)
            for b in range(B):
                big = cf * x[c, b, ki]
                o = out[b, i]
                s_ = o + big
                bp = s_ - o
                comp[b, i] += ((o - (s_ - bp)) + (big - bp)) + cf * vals[b]
                out[b, i] = s_


@nb.njit(cache=True)
def _add_identity(x: np.ndarray, out: np.ndarray, comp: np.ndarray, coef: float, start: int) -> None:
    for b in range(x.shape[0]):
        for i in range(out.shape[1]):
            big = coef * x[b, start + i]
            o = out[b, i]
            s_ = o + big
            bp = s_ - o
            comp[b, i] += (o - (s_ - bp)) + (big - bp)
            out[b, i] = s_


@nb.njit(cache=True)
def _advance(d: np.ndarray, h: int, tol: float, maxiter: int) -> tuple:
    """Solve a_n = d(n + a_n) (samples) by fixed-point iteration; NaN where undefined."""
    n = d.shape[0]
    a = d.copy()
    base = np.arange(n)
    it = 0
    err = np.inf
    while it < maxiter:
        new = _interp_shift(d, base, -a, h)
        err = 0.0
        for i in range(n):
            if np.isfinite(new[i]) and np.isfinite(a[i]):
                e = abs(new[i] - a[i])
                if e > err:
                    err = e
        a = new
        it += 1
        if err <= tol:
            break
    return a, it, err


@nb.njit(cache=True)
def _combine2(hi: np.ndarray, lo: np.ndarray, x: np.ndarray, c: float) -> None:
    """hi + c*x with TwoSum; the rounding error accumulates in lo (in place)."""
    for b in range(x.shape[0]):
        for i in range(x.shape[1]):
            y = c * x[b, i]
            h = hi[b, i]
            s_ = h + y
            bp = s_ - h
            lo[b, i] += (h - (s_ - bp)) + (y - bp)
            hi[b, i] = s_


@nb.njit(cache=True, boundscheck=False)
def _shift_rows(xt: np.ndarray, out: np.ndarray, src: np.ndarray, dst: np.ndarray, coefs: np.ndarray, width: int,
                tau: np.ndarray, start: int, h: int) -> None:
    """out[dst[k] + b, i] += coefs[k] * (shifted xt[:, src[k] + b])(start + i) for blocks k, b < width.

    ``xt`` (n, R) is sample-major: the weights are computed once per sample for every block
    and row, and the rows are the innermost loop -- eight (then four) rows at a time in
    independent sums, so the loads are contiguous vectors and no sum is reordered (strict
    IEEE, the same bits fresh or from the cache). ``out`` (R_out, m) is row-major; its
    writes for one sample stride across rows but stay in cache from one sample to the next.
    No compensation: regressors are small, slowly varying signals with no terms that cancel.
    """
    m = out.shape[1]
    nt = 2 * h
    invden = _denominators(h)
    w = np.empty(nt)
    b8 = width - width % 8
    b4 = width - width % 4
    for i in range(m):
        ki, eps = _split(start + i, tau[start + i])
        base = ki - (h - 1)
        if eps != 0.0:
            _weights_fast(eps, h, invden, w)
        for k in range(src.shape[0]):
            s0 = src[k]
            d0 = dst[k]
            cf = coefs[k]
            if eps == 0.0:
                for b in range(width):
                    out[d0 + b, i] += cf * xt[ki, s0 + b]
                continue
            for b0 in range(0, b8, 8):
                a0 = a1 = a2 = a3 = a4 = a5 = a6 = a7 = 0.0
                c0 = s0 + b0
                for j in range(nt):
                    wj = w[j]
                    row = xt[base + j, c0:c0 + 8]  # constant indices below: no wraparound checks
                    a0 += wj * row[0]
                    a1 += wj * row[1]
                    a2 += wj * row[2]
                    a3 += wj * row[3]
                    a4 += wj * row[4]
                    a5 += wj * row[5]
                    a6 += wj * row[6]
                    a7 += wj * row[7]
                e0 = d0 + b0
                out[e0, i] += cf * a0
                out[e0 + 1, i] += cf * a1
                out[e0 + 2, i] += cf * a2
                out[e0 + 3, i] += cf * a3
                out[e0 + 4, i] += cf * a4
                out[e0 + 5, i] += cf * a5
                out[e0 + 6, i] += cf * a6
                out[e0 + 7, i] += cf * a7
            if b4 > b8:
                a0 = a1 = a2 = a3 = 0.0
                c0 = s0 + b8
                for j in range(nt):
                    wj = w[j]
                    row = xt[base + j, c0:c0 + 4]
                    a0 += wj * row[0]
                    a1 += wj * row[1]
                    a2 += wj * row[2]
                    a3 += wj * row[3]
                e0 = d0 + b8
                out[e0, i] += cf * a0
                out[e0 + 1, i] += cf * a1
                out[e0 + 2, i] += cf * a2
                out[e0 + 3, i] += cf * a3
            for b in range(b4, width):
                a0 = 0.0
                for j in range(nt):
                    a0 += w[j] * xt[base + j, s0 + b]
                out[d0 + b, i] += cf * a0


@nb.njit(cache=True, boundscheck=False)
def _copy_rows(xt: np.ndarray, out: np.ndarray, src: np.ndarray, dst: np.ndarray, coefs: np.ndarray, width: int,
               start: int) -> None:
    """The identity chain of :func:`_shift_rows`: out[dst[k] + b, i] += coefs[k] * xt[start + i, src[k] + b]."""
    for k in range(src.shape[0]):
        for b in range(width):
            for i in range(out.shape[1]):
                out[dst[k] + b, i] += coefs[k] * xt[start + i, src[k] + b]


@nb.njit(cache=True)
def _transpose_into(x: np.ndarray, out: np.ndarray, col: int) -> None:
    """out[i, col + r] = x[r, i] in 64 x 64 tiles, the inner loop along ``out``'s rows (a plain
    strided copy misses the cache on every element: 10x slower for 192 x 1e5)."""
    rows, n = x.shape
    for r0 in range(0, rows, 64):
        r1 = min(r0 + 64, rows)
        for i0 in range(0, n, 64):
            i1 = min(i0 + 64, n)
            for i in range(i0, i1):
                for r in range(r0, r1):
                    out[i, col + r] = x[r, i]



@nb.njit(cache=True, boundscheck=False)
def _all_finite(x: np.ndarray) -> bool:
    """No NaN or inf in the 2-D array ``x`` (one pass, no temporary array)."""
    ok = True
    for b in range(x.shape[0]):
        for i in range(x.shape[1]):
            ok &= np.isfinite(x[b, i])
    return ok


@nb.njit(cache=True, boundscheck=False)
def _scale_checked(arr: np.ndarray, fs: float, out: np.ndarray) -> bool:
    """out = arr * fs; False if some value is NaN, inf or negative (one pass)."""
    ok = True
    for k in range(arr.shape[0]):
        for i in range(arr.shape[1]):
            v = arr[k, i]
            out[k, i] = v * fs
            ok &= np.isfinite(v) and v >= 0.0
    return ok
