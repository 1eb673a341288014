r"""Nested time-varying delays and Lagrange fractional-delay evaluation.

Operators act on uniformly sampled series :math:`x_n = x(t_0 + n/f_s)`.  For an atomic
operator write :math:`O x(t) = x(t - s(t))` with shift :math:`s = d_{ij}` for
:math:`D_{ij}` and :math:`s = -a_{ij}` for :math:`A_{ij}`, where the advancement solves

.. math::  a_{ij}(t) = d_{ji}\bigl(t + a_{ij}(t)\bigr)

by fixed-point iteration (contraction factor :math:`|\dot d| \approx 10^{-8}`), so that
:math:`A_{ij}` is the *exact* inverse of :math:`D_{ji}`.  A chain
:math:`O_1 \cdots O_m` (leftmost outermost) is one shift by the nested total

.. math::  \tau_0 = 0,\qquad \tau_l(t) = \tau_{l-1}(t) + s_l\bigl(t - \tau_{l-1}(t)\bigr),

i.e. :math:`O_1 O_2 x(t) = x(t - s_1(t) - s_2(t - s_1(t)))`.  The delays are evaluated at
the nested times with a low-order Lagrange interpolant of the ``ltt`` samples
(``delay_order``, default 5; delays are smooth, its error is < 1e-20 s for orbital
delays), and the signal once per chain with an odd-order Lagrange interpolant (``order``,
default 31) on the :math:`N+1` nodes :math:`k-(N-1)/2, \dots, k+(N+1)/2` around
:math:`u = n - \tau_m f_s`, :math:`k = \lfloor u\rfloor`:

.. math::  \hat x(u) = \sum_j w_j(\epsilon)\, x_{k+j},\qquad
           w_j(\epsilon) = \prod_{l\ne j}\frac{\epsilon - l}{j - l},\qquad \epsilon = u - k.

The weights of a chain are computed once per sample and applied to every signal of the
batch in the same pass (:class:`ChainPlan`).  Samples whose stencil (or any delay
evaluation on the way) leaves the data are *invalid*; a plan reports the contiguous valid
index range — nothing is zero-padded.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from .. import labels
from .combination import Chain, parse_chain, split_operator
from .fused import fused_apply
from .kernels import (_accumulate, _add_identity, _combine2, _copy_rows, _interp_shift, _scale_checked, _shift_rows,
                      _transpose_into, _valid_mask)
from .nesting import advance, nest_into, valid_bounds
from .rows import rows_pass, split_outputs

# ----------------------------------------------------------------------------- delay model


def _check_order(order: int, what: str = "order") -> int:
    if isinstance(order, bool) or int(order) != order or order < 1 or int(order) % 2 == 0:
        raise ValueError(f"Lagrange {what} must be an odd positive integer, got {order!r}")
    return int(order)


def _check_delays(arr: np.ndarray) -> None:
    """Raise naming the first link whose delays are not finite or negative."""
    for k, link in enumerate(labels.LINKS):
        bad = ~np.isfinite(arr[k])
        if bad.any():
            raise ValueError(f"delay d_{link} has {int(bad.sum())} non-finite samples (first at index "
                             f"{int(np.argmax(bad))})")
        if np.any(arr[k] < 0):
            raise ValueError(f"delay d_{link} has negative values (min {arr[k].min()!r} s)")


class DelayModel:
    r"""Light travel times of the six links on the measurement time grid.

    Parameters
    ----------
    ltt
        Delays :math:`d_{ij}(t)` in s, shaped (6, n) in the order ``labels.LINKS``
        (``12, 23, 31, 13, 32, 21``), or a mapping link -> (n,) array; constants
        (shape (6,)) are broadcast to ``n`` samples when ``n`` is given.
    fs
        Sampling rate (Hz) of ``ltt`` and of the measurements.
    delay_order
        Odd Lagrange order used to evaluate delays at nested times.
    n
        Number of samples (needed only for constant delays).
    """

    def __init__(self, ltt, fs: float, *, delay_order: int = 5, n: int | None = None,
                 adv_tol: float = 1e-16, adv_maxiter: int = 50):
        if not (isinstance(fs, (int, float, np.floating, np.integer)) and np.isfinite(fs) and fs > 0):
            raise ValueError(f"sampling rate fs must be a positive finite number, got {fs!r}")
        self.fs = float(fs)
        self.delay_order = _check_order(delay_order, "delay_order")
        if isinstance(ltt, Mapping):
            missing = [l for l in labels.LINKS if l not in ltt]
            extra = [k for k in ltt if k not in labels.LINKS]
            if extra:
                raise ValueError(f"ltt mapping has unknown links {extra}; links are {labels.LINKS}")
            if missing:
                raise ValueError(f"ltt mapping lacks links {missing}")
            arr = np.stack([np.broadcast_to(np.asarray(ltt[l], dtype=float), np.shape(ltt[labels.LINKS[0]]))
                            for l in labels.LINKS])
        else:
            arr = np.asarray(ltt, dtype=float)
        if arr.ndim == 1:
            if arr.shape[0] != 6 or n is None:
                raise ValueError(f"ltt must be shaped (6, n) (links {labels.LINKS} x time); got shape {arr.shape}"
                                 + ("" if arr.shape[0] != 6 else " without n for constant delays"))
            arr = np.repeat(arr[:, None], int(n), axis=1)
        if arr.ndim != 2 or arr.shape[0] != 6:
            raise ValueError(f"ltt must be shaped (6, n) (links {labels.LINKS} x time); got shape {arr.shape}")
        arr = np.ascontiguousarray(arr)
        samples = np.empty_like(arr)
        if not _scale_checked(arr, self.fs, samples):
            _check_delays(arr)
        if arr.shape[1] < self.delay_order + 1:
            raise ValueError(f"ltt has {arr.shape[1]} samples, fewer than the {self.delay_order + 1} "
                             "the delay interpolation needs")
        self.n = arr.shape[1]
        self.ltt = arr
        self._samples = {link: samples[k] for k, link in enumerate(labels.LINKS)}
        self._adv: dict[str, np.ndarray] = {}
        self.adv_tol = float(adv_tol)
        self.adv_maxiter = int(adv_maxiter)
        self.adv_info: dict[str, tuple[int, float]] = {}

    @property
    def _h_delay(self) -> int:
        return (self.delay_order + 1) // 2

    def delay_samples(self, link: str) -> np.ndarray:
        """:math:`d_{ij} f_s` on the grid (samples)."""
        return self._samples[labels.check_link(link)]

    def advancement_samples(self, link: str) -> np.ndarray:
        r""":math:`a_{ij} f_s` on the grid, :math:`a_{ij}(t) = d_{ji}(t + a_{ij}(t))`.

        NaN where :math:`t + a_{ij}` leaves the delay grid.  Raises if the iteration does
        not converge (a delay rate near 1 would be unphysical).
        """
        link = labels.check_link(link)
        if link not in self._adv:
            d = self._samples[link[::-1]]
            # tolerance in samples; float64 resolution of ~3 samples is ~4e-16
            a, it, err = advance(d, self._h_delay, self.adv_tol * self.fs, self.adv_maxiter)
            if not err <= self.adv_tol * self.fs * 10:
                raise ValueError(f"advancement A_{link} (inverse of D_{link[::-1]}) did not converge: "
                                 f"max update {err / self.fs:.3e} s after {it} iterations")
            self._adv[link] = a
            self.adv_info[link] = (int(it), float(err / self.fs))
        return self._adv[link]

    def shift_samples(self, op: str) -> np.ndarray:
        """Atomic shift s (samples) with O x(t) = x(t - s(t)) on the grid."""
        kind, link = split_operator(op)
        if kind == "D":
            return self.delay_samples(link)
        return -self.advancement_samples(link)

    def nested_shift(self, chain: Sequence[str], prefix: np.ndarray | None = None) -> np.ndarray:
        r"""Total shift :math:`\tau` (samples) of ``chain`` on the grid; NaN where undefined.

        ``prefix`` is the total shift of ``chain[:-1]`` when already known.
        """
        chain = parse_chain(chain)
        if prefix is not None:
            if not chain:
                raise ValueError("prefix given for an empty chain")
            return nest_into(prefix, self.shift_samples(chain[-1]), self._h_delay, np.empty(self.n))
        tau = np.zeros(self.n)
        for op in chain:
            tau = nest_into(tau, self.shift_samples(op), self._h_delay, np.empty(self.n))
        return tau

    def sliced(self, sl: slice) -> "DelayModel":
        """Delay model on a sub-range of the grid (e.g. the valid range of η); the same range
        gives the same model, so its advancements are solved once."""
        key = sl.indices(self.ltt.shape[1])
        cache = self.__dict__.setdefault("_sliced", {})
        if key not in cache:
            cache[key] = DelayModel(self.ltt[:, sl], self.fs, delay_order=self.delay_order,
                                    adv_tol=self.adv_tol, adv_maxiter=self.adv_maxiter)
        return cache[key]


class BandLimitedSeries:
    """A band-limited series stored at ``fs_sim = fs * oversample``.

    :meth:`sample` evaluates it on the output grid :math:`t_n = t_0 + n/f_s` minus a
    shift, keeping the integer grid index and the (small) shift apart so the fractional
    position is exact to ~1e-16 samples (forming ``t - d`` with t ~ 1e4 s would cost a
    1e-12 s timing error, i.e. 1e-13 m on a 100 m laser phase).
    """

    def __init__(self, values: np.ndarray, fs: float, oversample: int, offset: int, n_out: int,
                 order: int = 31):
        self.values = np.ascontiguousarray(values, dtype=float)
        self.fs = float(fs)
        self.oversample = int(oversample)
        self.offset = int(offset)
        self.n_out = int(n_out)
        self.h = (order + 1) // 2

    def sample(self, shift: np.ndarray | float = 0.0) -> np.ndarray:
        """Values at t_n - shift_n (shift in s, scalar or (n_out,))."""
        base = self.offset + self.oversample * np.arange(self.n_out, dtype=np.int64)
        sh = np.broadcast_to(np.asarray(shift, dtype=float) * self.fs * self.oversample, (self.n_out,))
        return self._interp(base, sh)

    def sample_fine(self, start: int, count: int, shift: np.ndarray | float = 0.0) -> np.ndarray:
        """Values on the fine grid, ``count`` samples from fine index ``start`` (fine index
        ``oversample * n`` is output sample n), minus a shift (s, scalar or (count,))."""
        base = self.offset + int(start) + np.arange(int(count), dtype=np.int64)
        sh = np.broadcast_to(np.asarray(shift, dtype=float) * self.fs * self.oversample, (int(count),))
        return self._interp(base, sh)

    def _interp(self, base: np.ndarray, shift: np.ndarray) -> np.ndarray:
        out = _interp_shift(self.values, base, np.ascontiguousarray(shift), self.h)
        if not np.all(np.isfinite(out)):
            raise ValueError("BandLimitedSeries evaluated outside its support; simulate a longer margin")
        return out


# ----------------------------------------------------------------------------- plans


def _combine(series: list[np.ndarray], coefs: np.ndarray) -> np.ndarray:
    """(2, B, n): hi = fl(sum c_k x_k) and lo = its rounding error (compensated sum)."""
    out = np.zeros((2,) + series[0].shape)
    for x, c in zip(series, coefs):
        _combine2(out[0], out[1], np.ascontiguousarray(x, dtype=float), float(c))
    return out


class ChainPlan:
    r"""Precomputed shifts for a set of chains over one delay model.

    Every chain's total shift comes from a depth-first walk over the chains sorted
    lexicographically, so a shared prefix (``D_13 D_31 …``) is nested once.  The valid
    range is the intersection of every chain's valid samples.  Shifts are kept in memory
    when they fit in ``max_bytes`` (default 256 MB), else recomputed by :meth:`apply`.

    Parameters
    ----------
    chains
        Operator chains (canonical or any form accepted by ``parse_chain``).
    delays
        :class:`DelayModel`.
    order
        Odd Lagrange order for the signal interpolation (default 31).
    """

    def __init__(self, chains: Iterable[Sequence[str]], delays: DelayModel, order: int = 31,
                 label: str = "combination", max_bytes: int = 256 * 2**20):
        self.order = _check_order(order)
        self.h = (self.order + 1) // 2
        self.delays = delays
        self.label = label
        self.chains: list[Chain] = sorted({parse_chain(c) for c in chains})
        n = delays.n
        self._store = len(self.chains) * n * 8 <= max_bytes
        self.tau: dict[Chain, np.ndarray] = {}
        # stored shifts: one row per chain (the fused pass reads them in place)
        self._tau_rows = np.empty((len(self.chains), n)) if self._store else None
        self._row = {ch: k for k, ch in enumerate(self.chains)}
        bounds = []
        for ch, tau in self._walk(self.chains, self._tau_rows):
            if self._store:
                self.tau[ch] = tau
            bounds.append(valid_bounds(tau, n, self.h))
        self.valid = self._valid_range(bounds)

    def _valid_range(self, bounds: Sequence[tuple[int, int, int]]) -> slice:
        """The intersection of the chains' valid samples, from each chain's (first, last,
        count); a chain with a gap (or none valid) is checked sample by sample."""
        delays, label, n = self.delays, self.label, self.delays.n
        if all(c > 0 and c == last - first + 1 for first, last, c in bounds):
            start = max(b[0] for b in bounds)
            stop = min(b[1] for b in bounds) + 1
            idx = np.arange(start, max(start, stop))
        else:
            valid = np.ones(n, dtype=bool)
            for _, tau in self._walk(self.chains):
                valid &= _valid_mask(tau, n, self.h)
            idx = np.flatnonzero(valid)
        if idx.size == 0:
            longest = max(self.chains, key=len)
            span = sum(abs(float(np.mean(delays.delay_samples(split_operator(op)[1] if op[0] == "D"
                                                            else split_operator(op)[1][::-1]))))
                       for op in longest) / delays.fs
            need = span + 2 * self.h / delays.fs
            raise ValueError(
                f"{label}: measurements of {n} samples ({n / delays.fs:.3f} s) are shorter than the longest "
                f"chain needs: chain [{', '.join(longest)}] shifts by about {span:.3f} s plus a "
                f"{2 * self.h}-point Lagrange stencil (about {need:.3f} s); no valid sample is left")
        start, stop = int(idx[0]), int(idx[-1]) + 1
        if idx.size != stop - start:
            raise ValueError(f"{label}: valid samples are not contiguous (do the delays jump?); "
                             f"{stop - start - idx.size} invalid samples inside [{start}, {stop})")
        return slice(start, stop)

    def _walk(self, chains: Sequence[Chain], rows: np.ndarray | None = None):
        """Yield (chain, total shift in samples) for sorted ``chains``, sharing prefixes;
        with ``rows``, a plan chain's shift is written into its row."""
        n = self.delays.n
        hd = self.delays._h_delay
        stack: list[tuple[Chain, np.ndarray]] = []
        zero = np.zeros(n)
        for ch in chains:
            while stack and stack[-1][0] != ch[: len(stack[-1][0])]:
                stack.pop()
            pre, tau = stack[-1] if stack else ((), zero)
            for l in range(len(pre), len(ch)):
                r = self._row.get(ch[: l + 1]) if rows is not None else None
                dest = rows[r] if r is not None else np.empty(n)
                tau = nest_into(tau, self.delays.shift_samples(ch[l]), hd, dest)
                stack.append((ch[: l + 1], tau))
            if not ch and rows is not None:
                rows[self._row[ch]] = 0.0
                yield ch, rows[self._row[ch]]
            else:
                yield ch, (tau if ch else zero)

    @property
    def n_valid(self) -> int:
        """Number of valid samples."""
        return self.valid.stop - self.valid.start

    def apply(self, chain_terms: Mapping[Chain, Sequence[tuple]], batch: int) -> np.ndarray:
        r"""Sum over chains of coefficient × shifted signal, on the valid range.

        ``chain_terms[chain]`` lists ``(signal (B, n), coefficient)`` pairs that meet that
        chain (summed into all ``batch`` output rows, B == batch), or
        ``(signal (B, n), coefficient, row)`` triples whose B rows go to output rows
        ``row … row+B-1`` (used to push many regressors through different polynomials in
        one pass).  Every chain must be one of the plan's.  Returns (batch, n_valid).
        """
        terms_by_chain = {parse_chain(ch): list(t) for ch, t in chain_terms.items() if t}
        unknown = set(terms_by_chain) - set(self.chains)
        if unknown:
            raise ValueError(f"{self.label}: chains {sorted(unknown)} are not in this plan")
        wanted = sorted(terms_by_chain)
        if self._store and all(len(t) == 2 for ch in wanted for t in terms_by_chain[ch]):
            rows = [self._row[ch] if ch else -1 for ch in wanted]
            return fused_apply(self._tau_rows, rows, [terms_by_chain[ch] for ch in wanted], self.valid.start,
                               self.n_valid, self.h, batch)
        return self._apply_by_chain(terms_by_chain, wanted, batch)

    def _apply_by_chain(self, terms_by_chain: Mapping[Chain, list[tuple]], wanted: Sequence[Chain],
                        batch: int) -> np.ndarray:
        """:meth:`apply` one kernel pass per chain (output-row triples, or shifts not stored):
        the same operations per sample as the fused pass, so the same bits."""
        start = self.valid.start
        out = np.zeros((batch, self.n_valid))
        comp = np.zeros((batch, self.n_valid))
        source = ((ch, self.tau[ch]) for ch in wanted) if self._store else self._walk(wanted)
        for ch, tau in source:
            groups: dict[int | None, list[tuple[np.ndarray, float]]] = {}
            for term in terms_by_chain[ch]:
                row = term[2] if len(term) > 2 else None
                groups.setdefault(row, []).append((term[0], float(term[1])))
            for row, terms in groups.items():
                if row is None:
                    o, cp = out, comp
                else:
                    bsz = terms[0][0].shape[0]
                    o, cp = out[row:row + bsz], comp[row:row + bsz]
                coefs = np.array([t[1] for t in terms], dtype=float)
                if not ch:
                    # identity: exact copy, no interpolation
                    for (x, c) in terms:
                        _add_identity(np.ascontiguousarray(x), o, cp, float(c), start)
                    continue
                if len(terms) == 1:
                    x = np.ascontiguousarray(terms[0][0])[None]
                else:
                    # interpolation is linear: combine the series first (TwoSum-compensated,
                    # the rounding part travels as a second series), then one pass per chain
                    x = _combine([t[0] for t in terms], coefs)
                    coefs = np.ones(2)
                _accumulate(x, o, cp, coefs, tau, start, self.h)
        out += comp
        return out

    def apply_blocks(self, chain_blocks: Mapping[Chain, Sequence[tuple[int, float, int]]], xt: np.ndarray,
                     width: int, n_out: int) -> np.ndarray:
        r"""Blocks of ``width`` rows of ``xt`` (n, R), sample-major, through the chains at once.

        ``chain_blocks[chain]`` lists ``(source row, coefficient, output row)``: rows
        ``source … source+width-1`` of ``xt``, shifted by the chain and scaled, add to output rows
        ``output …``. One kernel call per chain computes the interpolation weights once per
        sample for all its blocks. Returns (n_out, n_valid).
        """
        xt = np.ascontiguousarray(xt, dtype=float)
        if xt.shape[0] != self.delays.n:
            raise ValueError(f"{self.label}: signals have {xt.shape[0]} samples, the delays have {self.delays.n}")
        blocks = {parse_chain(ch): list(b) for ch, b in chain_blocks.items() if b}
        unknown = set(blocks) - set(self.chains)
        if unknown:
            raise ValueError(f"{self.label}: chains {sorted(unknown)} are not in this plan")
        start = self.valid.start
        out = np.zeros((n_out, self.n_valid))
        wanted = sorted(blocks)
        source = ((ch, self.tau[ch]) for ch in wanted) if self._store else self._walk(wanted)
        for ch, tau in source:
            src = np.array([b[0] for b in blocks[ch]], dtype=np.int64)
            coefs = np.array([b[1] for b in blocks[ch]], dtype=float)
            dst = np.array([b[2] for b in blocks[ch]], dtype=np.int64)
            if not ch:
                _copy_rows(xt, out, src, dst, coefs, width, start)
            else:
                _shift_rows(xt, out, src, dst, coefs, width, tau, start, self.h)
        return out

    def apply_rows(self, chain_blocks: Mapping[Chain, Sequence[tuple[int, float, int]]], arrays: Sequence[np.ndarray],
                   width: int, n_out: int, drift: tuple[np.ndarray, Sequence[int], Sequence[int]] | None = None,
                   split: int = 1) -> np.ndarray | list[np.ndarray]:
        r""":meth:`apply_blocks` on row-major arrays read in place: the same sums, the same bits.

        ``arrays[k]`` is (width, n); ``chain_blocks[chain]`` lists ``(k, coefficient, output
        row)``: the rows of array k, shifted by the chain and scaled, add to output rows
        ``output …``. Returns (n_out, n_valid), or with ``split`` > 1 a list of ``split``
        separate arrays of n_out / split consecutive rows each (:func:`tqpipe.tdi.rows.rows_pass`).

        ``drift = (dt, const, drift_rows)``: row b of an array adds to output row
        ``output + const[b]`` and, times :math:`dt - \tau_c` (``dt`` (n,) s, :math:`\tau_c` the
        chain's delay), to row ``output + drift_rows[b]`` (negative offsets: none); see
        :func:`tqpipe.tdi.rows.rows_pass`.
        """
        arrays = [np.ascontiguousarray(a, dtype=float) for a in arrays]
        for a in arrays:
            if a.shape != (width, self.delays.n):
                raise ValueError(f"{self.label}: signals shaped {a.shape}, expected ({width}, {self.delays.n})")
        blocks = {parse_chain(ch): list(b) for ch, b in chain_blocks.items() if b}
        unknown = set(blocks) - set(self.chains)
        if unknown:
            raise ValueError(f"{self.label}: chains {sorted(unknown)} are not in this plan")
        wanted = sorted(blocks)
        if not self._store and drift is not None:
            return self._drift_rows_unstored(blocks, arrays, width, n_out, drift, split)
        if not self._store:  # shifts not kept: the sample-major kernel, chain by chain
            xt = self._sample_major(arrays, width)
            moved = {ch: [(k * width, c, d) for k, c, d in b] for ch, b in blocks.items()}
            outs = split_outputs(n_out, self.n_valid, split) if split > 1 else None  # checked before the pass
            out = self.apply_blocks(moved, xt, width, n_out)
            if outs is None:
                return out
            for dst, part in zip(outs, np.split(out, split)):  # copied into separate arrays
                dst[:] = part
            return outs
        chains = [(self._row[ch] if ch else -1, blocks[ch]) for ch in wanted]
        full = None if drift is None else (*drift, self.delays.fs)
        outs = split_outputs(n_out, self.n_valid, split)
        rows_pass(self._tau_rows, chains, arrays, width, self.valid, outs, self.h, full)
        return outs[0] if split == 1 else outs

    def _sample_major(self, arrays: list[np.ndarray], width: int) -> np.ndarray:
        """The (width, n) arrays side by side as one (n, width · len(arrays)) array."""
        xt = np.empty((self.delays.n, width * len(arrays)))
        for k, a in enumerate(arrays):
            _transpose_into(a, xt, k * width)
        return xt

    def _drift_rows_unstored(self, blocks: dict, arrays: list[np.ndarray], width: int, n_out: int,
                             drift: tuple, split: int = 1) -> np.ndarray | list[np.ndarray]:
        """:meth:`apply_rows` with ``drift`` when the shifts are not kept: each chain's shifted rows
        from the sample-major kernel, then added to their constant and drift rows."""
        dt, const, drift_rows = drift
        start, stop = self.valid.start, self.valid.stop
        xt = self._sample_major(arrays, width)
        outs = split_outputs(n_out, self.n_valid, split)
        out = [row for part in outs for row in part]  # the output rows, wherever their array
        for ch, tau in self._walk(sorted(blocks)):
            fac = dt[start:stop] - (tau[start:stop] / self.delays.fs if ch else 0.0)
            for k, a, d in blocks[ch]:  # block by block: a chain's blocks at once would hold them all at this length
                shifted = np.zeros((width, self.n_valid))
                one = np.array([k * width]), np.array([0]), np.array([1.0])
                if ch:
                    _shift_rows(xt, shifted, *one, width, tau, start, self.h)
                else:
                    _copy_rows(xt, shifted, *one, width, start)
                for b in range(width):
                    if const[b] >= 0:
                        out[d + const[b]] += a * shifted[b]
                    if drift_rows[b] >= 0:
                        out[d + drift_rows[b]] += a * (fac * shifted[b])
        return outs[0] if split == 1 else outs
