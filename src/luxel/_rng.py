"""Counter-based random numbers: (seed, particle, texel, sample, dimension) -> uniform.

No state: every number is a hash of its key, so a bake gives the same bits whatever the
thread count, chunk size or interruption. The mixer is splitmix64's finaliser (Steele,
Lea & Flood 2014), applied to the key words one after another.
"""

from __future__ import annotations

import numpy as np

from .config import njit

_M64 = 0xFFFFFFFFFFFFFFFF


@njit
def mix64(z):
    """splitmix64 finaliser: a bijective avalanche of a uint64."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit
def hash_key(a, b, c, d):
    """uint64 hash of four integer key words."""
    h = mix64(np.uint64(a) + np.uint64(0x9E3779B97F4A7C15))
    h = mix64(h ^ (np.uint64(b) + np.uint64(0x632BE59BD9B4E019)))
    h = mix64(h ^ (np.uint64(c) + np.uint64(0x85157AF5D5B1A28F)))
    return mix64(h ^ (np.uint64(d) + np.uint64(0xD6E8FEB86659FD93)))


@njit
def to_unit(h):
    """uint64 -> float64 uniform in [0, 1) from the top 53 bits."""
    return np.float64(h >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit
def uniform(key, dim):
    """Uniform [0, 1) for a uint64 ``key`` and dimension ``dim``."""
    return to_unit(mix64(key ^ (np.uint64(dim) * np.uint64(0xD1342543DE82EF95) + np.uint64(1))))


def uniform_np(seed: int, a: np.ndarray, b: np.ndarray, c: np.ndarray, dim: int) -> np.ndarray:
    """Vectorised NumPy twin of ``uniform(hash_key(seed, a, b, c), dim)`` (for tests)."""
    out = np.empty(np.broadcast(a, b, c).shape)
    aa, bb, cc = np.broadcast_arrays(a, b, c)
    for idx in np.ndindex(out.shape):
        out[idx] = uniform(np.uint64(hash_key(seed, aa[idx], bb[idx], cc[idx])), np.uint64(dim))
    return out
