"""The fused evaluation and the block nesting give the bits of the per-chain kernels they replace.

Every block kind is exercised: regular blocks (one integer shift, fractional positions),
blocks where the integer shift changes (delays sweeping across whole samples), samples
exactly on a node (integer delays), a batch axis, orders with and without a compiled
constant stencil, and one or two threads.
"""

from __future__ import annotations

import numpy as np
import pytest

from tqpipe.tdi import DelayModel, load_catalogue, on_carriers
from tqpipe.tdi import kernels
from tqpipe.tdi.delays import ChainPlan
from tqpipe.tdi.nesting import advance, interp_into, nest_into, valid_bounds
from tqpipe.testing import toy

FS = 5.0
N = 6000


def _rng(*key):
    return np.random.default_rng(np.random.SeedSequence([77, *key]))


def _sweeping(n: int) -> np.ndarray:
    """Delays that cross several whole samples over the record (fast, unphysical drift)."""
    t = np.arange(n) / FS
    base = toy.toy_delays(n, FS)
    return base + 0.3 * np.sin(2 * np.pi * t / (n / FS))[None] * np.arange(1, 7)[:, None] / 6


def _integer(n: int) -> np.ndarray:
    """Constant delays of whole samples: every stencil position is exactly on a node."""
    return np.repeat((np.array([3, 4, 3, 5, 4, 3], dtype=float) / FS)[:, None], n, axis=1)


DELAYS = {"toy": lambda n: toy.toy_delays(n, FS), "sweeping": _sweeping, "integer": _integer}


def _terms(comb, batch: int, n: int):
    sig = {m: _rng(k, batch).standard_normal((batch, n)) * 10 ** (k % 3) for k, m in enumerate(comb.measurements)}
    terms: dict = {}
    for m, poly in comb.items():
        for ch, c in poly.items():
            terms.setdefault(ch, []).append((sig[m], c))
    return terms


@pytest.mark.parametrize("delays", sorted(DELAYS))
@pytest.mark.parametrize("name,carriers,order,batch", [
    ("X", True, 31, 1), ("X", False, 31, 3), ("C3_14_r1", False, 31, 1), ("C3_14_r1", False, 7, 2),
    ("X", True, 21, 1), ("X", True, 41, 2)])
def test_fused_pass_has_the_bits_of_the_per_chain_kernels(delays, name, carriers, order, batch, monkeypatch):
    comb = load_catalogue()[name]
    comb = on_carriers(comb) if carriers else comb
    dm = DelayModel(DELAYS[delays](N), FS)
    plan = ChainPlan(comb.chains, dm, order=order)
    terms = _terms(comb, batch, N)
    wanted = sorted(terms)
    ref = plan._apply_by_chain(terms, wanted, batch)
    for threads in ("1", "2"):
        monkeypatch.setenv("TQPIPE_TDI_THREADS", threads)
        out = plan.apply(terms, batch)
        assert out.shape == ref.shape and out.tobytes() == ref.tobytes(), (delays, name, order, threads)


@pytest.mark.parametrize("delays", sorted(DELAYS))
def test_block_nesting_has_the_bits_of_nest_and_advance(delays, monkeypatch):
    ltt = DELAYS[delays](N)
    dm = DelayModel(ltt, FS)
    h = dm._h_delay
    d12, d21 = dm.delay_samples("12"), dm.delay_samples("21")
    first = kernels._nest(np.zeros(N), d12, h)
    for threads in ("1", "2"):
        monkeypatch.setenv("TQPIPE_TDI_THREADS", threads)
        assert nest_into(np.zeros(N), d12, h, np.empty(N)).tobytes() == first.tobytes()
        ref = kernels._nest(first, d21, h)
        assert nest_into(first, d21, h, np.empty(N)).tobytes() == ref.tobytes()
        base = np.arange(N)
        assert interp_into(-d21, d12, h, np.empty(N)).tobytes() == kernels._interp_shift(d12, base, -d21, h).tobytes()
        a_ref, it_ref, err_ref = kernels._advance(d21, h, 1e-16 * FS, 50)
        a, it, err = advance(d21, h, 1e-16 * FS, 50)
        assert a.tobytes() == a_ref.tobytes() and it == it_ref and err == err_ref
    tau = kernels._nest(ref, d12, h)
    for hs in (4, 16):
        mask = kernels._valid_mask(tau, N, hs)
        idx = np.flatnonzero(mask)
        assert valid_bounds(tau, N, hs) == (idx[0], idx[-1], idx.size)


def test_fused_pass_on_a_single_valid_sample_and_short_blocks():
    """Valid ranges shorter than a block and not a multiple of the stencil lanes."""
    comb = on_carriers(load_catalogue()["X"])
    for extra in (0, 1, 3, 130):
        ltt = toy.toy_delays(400, FS)
        dm = DelayModel(ltt, FS)
        plan = ChainPlan(comb.chains, dm, order=31)
        n_need = plan.valid.start + (400 - plan.valid.stop)
        n = n_need + 1 + extra
        dm = DelayModel(ltt[:, :n], FS)
        plan = ChainPlan(comb.chains, dm, order=31)
        terms = _terms(comb, 1, n)
        ref = plan._apply_by_chain(terms, sorted(terms), 1)
        assert plan.apply(terms, 1).tobytes() == ref.tobytes()



@pytest.mark.parametrize("delays", sorted(DELAYS))
@pytest.mark.parametrize("order", [21, 31, 7])
def test_rows_pass_has_the_bits_of_the_sample_major_kernels(delays, order, monkeypatch):
    """apply_rows (row-major, by blocks of samples) against apply_blocks (transposed copy)."""
    comb = load_catalogue()["C3_14_r1"]
    dm = DelayModel(DELAYS[delays](N), FS)
    width = 3
    arrays, blocks = [], {}
    for k, m in enumerate(comb.measurements):
        arrays.append(_rng(k, order).standard_normal((width, N)))
        for ch, c in comb.polynomial(m).items():
            for tail in ((), ("D_12",)):
                blocks.setdefault(ch + tail, []).append((k, c, (k % 4) * width))
    plan = ChainPlan(set(blocks), dm, order=order)
    xt = np.empty((N, width * len(arrays)))
    for k, a in enumerate(arrays):
        kernels._transpose_into(a, xt, k * width)
    ref = plan.apply_blocks({ch: [(k * width, c, d) for k, c, d in b] for ch, b in blocks.items()}, xt, width,
                            4 * width)
    for threads in ("1", "2"):
        monkeypatch.setenv("TQPIPE_TDI_THREADS", threads)
        out = plan.apply_rows(blocks, arrays, width, 4 * width)
        assert out.tobytes() == ref.tobytes(), (delays, order, threads)


def _smooth(key, rows: int, n: int) -> np.ndarray:
    """Band-limited rows (a few sines below 0.3 Hz): Lagrange interpolation is exact to ~1e-12 on them."""
    rng, t = _rng(*key), np.arange(n) / FS
    f = rng.uniform(0.01, 0.3, (rows, 4, 1))
    return np.sum(np.sin(2 * np.pi * f * t + rng.uniform(0, 6, (rows, 4, 1))), axis=1)


@pytest.mark.parametrize("delays", sorted(DELAYS))
@pytest.mark.parametrize("order", [21, 7])
def test_drift_rows_are_the_chain_of_x_dt(delays, order, monkeypatch):
    """Through a chain of delay τ the signal x·dt is (dt - τ)·(shifted x): the drift rows of
    apply_rows(drift=...) equal the chain of the explicit product x·dt to the interpolation's
    accuracy, the constant rows have the bits of the pass without drift, and the pass with the
    shifts kept, the one without (sample-major) and two threads agree."""
    comb = load_catalogue()["C3_14_r1"]
    dm = DelayModel(DELAYS[delays](N), FS)
    dt = np.arange(N) / FS - 300.0
    arrays, explicit, blocks = [], [], {}
    for k, m in enumerate(comb.measurements):
        x = _smooth((k, order), 2, N)
        arrays.append(x)
        explicit.append(np.stack([x[0], x[0] * dt, x[1], x[1] * dt]))
        for ch, c in comb.polynomial(m).items():
            for tail in ((), ("D_12",)):
                blocks.setdefault(ch + tail, []).append((k, c, (k % 3) * 4))
    drift = (dt, [0, 2], [1, 3])
    plan = ChainPlan(set(blocks), dm, order=order)
    got = plan.apply_rows(blocks, arrays, 2, 12, drift)
    ref = plan.apply_rows(blocks, explicit, 4, 12)
    const, slope = [0, 2, 4, 6, 8, 10], [1, 3, 5, 7, 9, 11]
    assert got[const].tobytes() == ref[const].tobytes()
    tol = {21: 1e-9, 7: 1e-4}[order]  # the interpolation error of x·dt against that of x
    np.testing.assert_allclose(got[slope], ref[slope], rtol=0, atol=tol * np.abs(ref[slope]).max())
    assert np.abs(got[slope] - ref[slope]).max() > 0  # not the same computation
    monkeypatch.setenv("TQPIPE_TDI_THREADS", "2")
    assert plan.apply_rows(blocks, arrays, 2, 12, drift).tobytes() == got.tobytes()
    unstored = ChainPlan(set(blocks), dm, order=order, max_bytes=0)
    np.testing.assert_allclose(unstored.apply_rows(blocks, arrays, 2, 12, drift), got, rtol=0,
                               atol=1e-13 * np.abs(got).max())


@pytest.mark.parametrize("stored", [True, False])
def test_split_outputs_have_the_bits_of_the_one_array(stored, monkeypatch):
    """apply_rows(split=S): S separate arrays (not views of one block) with the bits of the one
    array's consecutive rows, with and without drift rows, shifts kept or not, one and two threads;
    a split that does not divide the rows is refused."""
    comb = load_catalogue()["C3_14_r1"]
    dm = DelayModel(DELAYS[sorted(DELAYS)[0]](N), FS)
    dt = np.arange(N) / FS - 300.0
    arrays, blocks = [], {}
    for k, m in enumerate(comb.measurements):
        arrays.append(_smooth((k, 3), 2, N))
        for ch, c in comb.polynomial(m).items():
            for tail in ((), ("D_12",)):
                blocks.setdefault(ch + tail, []).append((k, c, (k % 3) * 4))
    plan = ChainPlan(set(blocks), dm, order=21, max_bytes=256 * 2**20 if stored else 0)
    for threads in ("1", "2"):
        monkeypatch.setenv("TQPIPE_TDI_THREADS", threads)
        for drift, width in (((dt, [0, 2], [1, 3]), 2), (None, 2)):
            one = plan.apply_rows(blocks, arrays, width, 12, drift)
            parts = plan.apply_rows(blocks, arrays, width, 12, drift, split=3)
            assert len(parts) == 3 and not any(np.shares_memory(a, b) for a in parts for b in parts if a is not b)
            assert np.concatenate(parts).tobytes() == one.tobytes(), (stored, threads, drift is None)
    with pytest.raises(ValueError, match="split = 5"):
        plan.apply_rows(blocks, arrays, 2, 12, None, split=5)
