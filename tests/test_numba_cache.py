"""The interpolation kernels (and the fused evaluation built on them) give the same bits
freshly compiled and loaded from numba's cache (with reassociating fastmath they did not),
in separate processes."""

from __future__ import annotations

import os
import subprocess
import sys

PROBE = r"""
import hashlib, numpy as np
from tqpipe.tdi import kernels as d
rng = np.random.default_rng(1)
n = 20000
y = np.cumsum(rng.standard_normal(n)) * 10
base = np.arange(n - 100, dtype=np.int64) + 40
a = d._interp_shift(y, base, rng.uniform(1, 20, base.size), 16)
x = np.ascontiguousarray(rng.standard_normal((2, 8, n)).cumsum(-1))
out = np.zeros((8, n - 200)); comp = np.zeros_like(out)
d._accumulate(x, out, comp, np.array([1.0, -0.5]), rng.uniform(30, 60, n), 100, 16)
from tqpipe.tdi import DelayModel, evaluate, load_catalogue, on_carriers
from tqpipe.testing import toy
X = on_carriers(load_catalogue()["X"])
dm = DelayModel(toy.toy_delays(3000, 5.0), 5.0)  # the fused pass and the block nesting
x2, _ = evaluate(X, {m: rng.standard_normal(3000) for m in X.measurements}, dm)
print(hashlib.sha256(a.tobytes() + out.tobytes() + comp.tobytes() + x2.tobytes()).hexdigest())
"""


def test_fresh_and_cached_kernels_give_the_same_bits(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    digests = [subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True,
                              check=True, timeout=600).stdout.strip() for _ in range(2)]
    assert any((tmp_path / "cache").rglob("*.nbi"))  # the second run loaded from the cache
    assert len(digests[0]) == 64 and digests[0] == digests[1]
