"""Sample points of the bake and the reference renderer: randomised Sobol' points in 4
dimensions (a shared helper: both stages sample the same way).

Dimensions 0-1 (a (0, m, 2)-net) choose the first ray's direction, 2-3 (a (1, m, 2)-net)
place the sample in the texel. ``sobol4_scrambled`` randomises a precomputed table of the first
S Sobol' points by a random digital shift (XOR) of each coordinate's top bits and a uniform
jitter below them, keyed by (seed, particle). A hash-based Owen scramble of every coordinate
(Burley, JCGT 2020) was the first version: same stratification at these sample counts, ~100 ns
more per sample. Direction numbers of dimensions 1-3 are Joe & Kuo's (new-joe-kuo-6.21201).
"""

from __future__ import annotations

import numpy as np

from ._rng import mix64, uniform
from .config import njit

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
    point digitally shifted by a random XOR per key (which keeps the net properties: (0, m, 2)
    for dimensions 0-1, (1, m, 2) for 2-3); below them the point is uniformly jittered inside its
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
