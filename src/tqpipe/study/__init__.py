"""The study built on the physics: one channel end to end, its product, claims and summary, the Cramér–Rao map, sweeps, seeds and the noise budget."""
