r"""The per-bin weighting of the frequency-domain estimator: :math:`Z_k = W_k R_k` as a BLAS operand.

fd's normal matrices are :math:`2\sum_k \mathrm{Re}(L_k^H W_k R_k)` with a (C, C) weight per
Fourier bin k (:mod:`tqpipe.estimation.frequency`). The products over k are real GEMMs on the
interleaved real and imaginary parts of L and Z (:func:`tqpipe.estimation.spectral.interleaved`);
this module forms :math:`Z_k = W_k R_k` in one pass over the bins. A ``numpy.einsum`` of the same
products took ~1 s per call at one day of data (86 000 bins, three channels, 48 parameters), ten
times the GEMMs themselves; the loop below does it in a small fraction of that with the same
operations in the same order (each product as ``einsum`` forms it, summed over the channels
d = 0, 1, … from zero), so the same bits.
"""

from __future__ import annotations

import logging

import numba as nb
import numpy as np

log = logging.getLogger(__name__)


@nb.njit(cache=True)
def _weigh(weight: np.ndarray, right: np.ndarray, out: np.ndarray) -> None:
    # right (C, q, m) and out (C, q, m) C-contiguous: the bins innermost, read and written in order
    n_bins, n_chan = weight.shape[0], weight.shape[1]
    for c in range(n_chan):
        for j in range(right.shape[1]):
            for k in range(n_bins):
                acc_re = 0.0
                acc_im = 0.0
                for d in range(n_chan):
                    w = weight[k, c, d]
                    r = right[d, j, k]
                    acc_re += w.real * r.real - w.imag * r.imag
                    acc_im += w.real * r.imag + w.imag * r.real
                out[c, j, k] = complex(acc_re, acc_im)


def weighted_spectra(weight: np.ndarray, right: np.ndarray) -> np.ndarray:
    r""":math:`Z[c, q, k] = \sum_d W[k, c, d]\,R[d, q, k]` for the weights W (m, C, C) and the
    spectra R (C, q, m), complex; (C, q, m), C-contiguous."""
    weight = np.ascontiguousarray(weight, dtype=complex)
    right = np.ascontiguousarray(right, dtype=complex)
    n_chan, q, m = right.shape
    if weight.shape != (m, n_chan, n_chan):
        raise ValueError(f"weight must be (bins, channels, channels) = {(m, n_chan, n_chan)}, got {weight.shape}")
    out = np.empty((n_chan, q, m), dtype=complex)
    _weigh(weight, right, out)
    return out
