r"""The per-bin weighting of the frequency-domain estimator: :math:`Z_k = W_k R_k` as BLAS operands.

fd's normal matrices are :math:`2\sum_k \mathrm{Re}(L_k^H W_k R_k)` with a (C, C) weight per
Fourier bin k (:mod:`tqpipe.estimation.frequency`). The products over k are two real GEMMs on
contiguous real and imaginary planes; this module forms the right-hand planes
:math:`Z_k = W_k R_k` in one pass over the bins. A ``numpy.einsum`` of the same products,
followed by the two plane copies, took ~1 s per call at one day of data (86 000 bins, three
channels, 48 parameters), ten times the GEMMs themselves; the loop below does it in ~0.08 s
with the same operations in the same order (each product as ``einsum`` forms it, summed over
the channels d = 0, 1, … from zero), so the same bits. fd's spectra are cut from their bins
by a mask, which leaves the rows contiguous bin by bin: they are read in that order, not copied.
"""

from __future__ import annotations

import logging

import numba as nb
import numpy as np

log = logging.getLogger(__name__)


@nb.njit(cache=True)
def _weigh(weight: np.ndarray, right_t: np.ndarray, out_re: np.ndarray, out_im: np.ndarray) -> None:
    # right_t (C, m, q), the rows contiguous: bin by bin
    n_bins, n_chan = weight.shape[0], weight.shape[1]
    for c in range(n_chan):
        base = c * n_bins
        for k in range(n_bins):
            for j in range(right_t.shape[2]):
                acc_re = 0.0
                acc_im = 0.0
                for d in range(n_chan):
                    w = weight[k, c, d]
                    r = right_t[d, k, j]
                    acc_re += w.real * r.real - w.imag * r.imag
                    acc_im += w.real * r.imag + w.imag * r.real
                out_re[j, base + k] = acc_re
                out_im[j, base + k] = acc_im


def weighted_planes(weight: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r"""Real and imaginary planes (q, C·m) of :math:`Z[q, c, k] = \sum_d W[k, c, d]\,R[d, q, k]`
    for the weights W (m, C, C) and the spectra R (C, q, m), complex; column c·m + k."""
    weight = np.ascontiguousarray(weight, dtype=complex)
    right = np.asarray(right, dtype=complex)
    n_chan, q, m = right.shape
    if weight.shape != (m, n_chan, n_chan):
        raise ValueError(f"weight must be (bins, channels, channels) = {(m, n_chan, n_chan)}, got {weight.shape}")
    out_re, out_im = np.empty((q, n_chan * m)), np.empty((q, n_chan * m))
    # fd's spectra are already in this order (a mask along the bins leaves it): no copy then
    _weigh(weight, np.ascontiguousarray(right.transpose(0, 2, 1)), out_re, out_im)
    return out_re, out_im
