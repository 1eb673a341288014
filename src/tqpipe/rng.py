"""Named random streams (``docs/conventions.md``).

Each noise stream gets its own generator from :class:`numpy.random.SeedSequence`, keyed by
the root seed and a stable tuple of names such as ``("laser", "12")``. The key is hashed with
SHA-256 (never Python's salted ``hash``), so adding, removing or disabling one stream never
changes another, whatever order the streams are drawn in.
"""

from __future__ import annotations

import hashlib

import numpy as np


def stream_key(*names: object) -> list[int]:
    """Stable 128-bit entropy words derived from ``names``."""
    if not names:
        raise ValueError("stream_key needs at least one name")
    digest = hashlib.sha256("\x1f".join(str(n) for n in names).encode()).digest()
    return [int.from_bytes(digest[i:i + 4], "little") for i in range(0, 16, 4)]


def stream_rng(seed: int, *names: object) -> np.random.Generator:
    """Generator for the stream ``names`` under root ``seed``."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return np.random.default_rng(np.random.SeedSequence([int(seed), *stream_key(*names)]))
