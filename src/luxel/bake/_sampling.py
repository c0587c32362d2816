"""Sample points for the bake: randomised Sobol' points in 4 dimensions.

``sobol4_scrambled`` (used by the bake) is a digitally shifted, jittered Sobol' net from a
precomputed table; ``sobol4_owen`` is the full hash-based Owen scramble, kept as the
reference it approximates (tests compare their stratification).


Dimensions 0-1 place the sample in the texel (area-uniform), 2-3 choose the first ray's
direction (cosine-weighted). Owen scrambling is done with Burley's hash-based nested uniform
scramble ("Practical Hash-based Owen Scrambling", JCGT 2020), keyed by (seed, particle,
texel) so every texel gets an independent randomisation. Burley's index shuffle is not
needed (each texel uses a prefix of its own scrambled sequence) and would cost a 32-bit
Sobol' evaluation per point instead of log2(S) bits. Direction numbers
of dimensions 1-3 are Joe & Kuo's (new-joe-kuo-6.21201).
"""

from __future__ import annotations

import numpy as np

from .._rng import hash_key, mix64, uniform
from ..config import njit

# Joe-Kuo primitive polynomials (degree s, coefficients a) and initial m values, dims 2..4.
_JK = [(1, 0, (1,)), (2, 1, (1, 3)), (3, 1, (1, 3, 1))]


def _direction_numbers() -> np.ndarray:
    """(4, 32) uint32 Sobol' direction numbers v[d, k] (bit 31 is the most significant)."""
    v = np.zeros((4, 32), np.uint64)
    for k in range(32):
        v[0, k] = 1 << (31 - k)  # dimension 0: van der Corput
    for d, (s, a, m) in enumerate(_JK, start=1):
        mm = list(m)
        for k in range(s, 32):
            x = mm[k - s] ^ (mm[k - s] << s)
            for q in range(1, s):
                if (a >> (s - 1 - q)) & 1:
                    x ^= mm[k - q] << q
            mm.append(x)
        for k in range(32):
            v[d, k] = mm[k] << (31 - k)
    return (v & 0xFFFFFFFF).astype(np.uint32)


SOBOL_V = _direction_numbers()


@njit
def _reverse32(x):
    x = ((x >> np.uint64(1)) & np.uint64(0x55555555)) | ((x & np.uint64(0x55555555)) << np.uint64(1))
    x = ((x >> np.uint64(2)) & np.uint64(0x33333333)) | ((x & np.uint64(0x33333333)) << np.uint64(2))
    x = ((x >> np.uint64(4)) & np.uint64(0x0F0F0F0F)) | ((x & np.uint64(0x0F0F0F0F)) << np.uint64(4))
    x = ((x >> np.uint64(8)) & np.uint64(0x00FF00FF)) | ((x & np.uint64(0x00FF00FF)) << np.uint64(8))
    return ((x >> np.uint64(16)) | (x << np.uint64(16))) & np.uint64(0xFFFFFFFF)


@njit
def _lk_permute(x, seed):
    """Laine-Karras style permutation (Burley 2020, improved constants), 32-bit."""
    m = np.uint64(0xFFFFFFFF)
    x = (x + seed) & m
    x ^= (x * np.uint64(0x6C50B47C)) & m
    x ^= (x * np.uint64(0xB82F1E52)) & m
    x ^= (x * np.uint64(0xC7AFE638)) & m
    x ^= (x * np.uint64(0x8D22F6E6)) & m
    return x


@njit
def owen_scramble(x, seed):
    """Nested uniform (Owen) scramble of a 32-bit integer, keyed by ``seed``."""
    return _reverse32(_lk_permute(_reverse32(x), seed & np.uint64(0xFFFFFFFF)))


@njit
def sobol_coord(v, d, index):
    """Dimension ``d`` of Sobol' point ``index`` as a 32-bit integer."""
    x = np.uint64(0)
    k = 0
    i = np.uint64(index)
    while i != np.uint64(0):
        if i & np.uint64(1):
            x ^= np.uint64(v[d, k])
        i >>= np.uint64(1)
        k += 1
    return x


def sobol_table(n: int) -> np.ndarray:
    """(n, 4) uint32: the first n points of the 4-dimensional Sobol' sequence (unscrambled)."""
    out = np.zeros((n, 4), np.uint32)
    for k in range(n):
        g = k
        b = 0
        x = [0, 0, 0, 0]
        while g:
            if g & 1:
                for d in range(4):
                    x[d] ^= int(SOBOL_V[d, b])
            g >>= 1
            b += 1
        out[k] = x
    return out


@njit
def sobol4_scrambled(table, key, k, m):
    """(u0, u1, u2, u3) in (0, 1): point ``k`` of a randomised Sobol' set keyed by ``key``.

    The top ``m`` bits of each coordinate (m = ceil(log2 S) for S samples) are the Sobol'
    point digitally shifted by a per-texel random XOR (which keeps the (0, m, 2)-net property
    of dimensions 0-1 and 2-3); below them the point is uniformly jittered inside its
    elementary interval. That is what Owen scrambling does at depths beyond m, for a table
    lookup, 2 hashes and 4 uniforms per point instead of a 32-bit scramble per coordinate
    (measured ~100 ns per sample cheaper).
    """
    h0 = mix64(key ^ np.uint64(0xA511E9B3C0FFEE01))
    h1 = mix64(key ^ np.uint64(0x63D83595B5297A4D))
    sh0 = h0 & np.uint64(0xFFFFFFFF)
    sh1 = h0 >> np.uint64(32)
    sh2 = h1 & np.uint64(0xFFFFFFFF)
    sh3 = h1 >> np.uint64(32)
    drop = np.uint64(32 - m)
    cell = 1.0 / (1 << m)
    base = np.uint64(4 * k + 8)
    u0 = (np.float64((np.uint64(table[k, 0]) ^ sh0) >> drop) + uniform(key, base)) * cell
    u1 = (np.float64((np.uint64(table[k, 1]) ^ sh1) >> drop) + uniform(key, base + np.uint64(1))) * cell
    u2 = (np.float64((np.uint64(table[k, 2]) ^ sh2) >> drop) + uniform(key, base + np.uint64(2))) * cell
    u3 = (np.float64((np.uint64(table[k, 3]) ^ sh3) >> drop) + uniform(key, base + np.uint64(3))) * cell
    return u0, u1, u2, u3


@njit
def sobol4_owen(v, key, k):
    """(u0, u1, u2, u3) in (0, 1): point ``k`` of the Owen-scrambled Sobol' set ``key``.

    The points are used in order (k = 0 .. S-1, a prefix of the sequence, well stratified for
    any S and a (0, m, 2)-net in every pair of dimensions 0-1, 2-3 for S = 2^m); each texel's
    key gives an independent scramble of every dimension.
    """
    idx = np.uint64(k)
    inv = 1.0 / 4294967296.0
    s0 = owen_scramble(sobol_coord(v, 0, idx), mix64(key ^ np.uint64(0xA511E9B3)))
    s1 = owen_scramble(sobol_coord(v, 1, idx), mix64(key ^ np.uint64(0x63D83595)))
    s2 = owen_scramble(sobol_coord(v, 2, idx), mix64(key ^ np.uint64(0x2B6E4E7B)))
    s3 = owen_scramble(sobol_coord(v, 3, idx), mix64(key ^ np.uint64(0xB5297A4D)))
    # Centre each value in its 2^-32 cell so that no coordinate is exactly 0.
    return ((np.float64(s0) + 0.5) * inv, (np.float64(s1) + 0.5) * inv,
            (np.float64(s2) + 0.5) * inv, (np.float64(s3) + 0.5) * inv)


@njit
def sobol4_owen_batch(v, seed, a, b, n):
    """(n, 4) float64: the first n points of the set keyed (seed, a, b) — for tests."""
    key = hash_key(seed, a, b, 0)
    out = np.empty((n, 4))
    for k in range(n):
        out[k, 0], out[k, 1], out[k, 2], out[k, 3] = sobol4_owen(v, key, k)
    return out
