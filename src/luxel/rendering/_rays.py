"""Primary rays of the camera raster: directions, visible points, ray-cast visibility (the
first of the two passes; ``_raster.py`` splats instead), the band order of the two-pass
kernels, and the box filter of supersampled images."""

from __future__ import annotations

import math

import numba
import numpy as np

from ..accel import closest_hit
from ..config import njit, pjit


@njit(inline="always")
def primary_dir(raster, u, v):
    """Unit direction of the camera ray through normalised image coordinates (u, v) in [-1, 1]
    (``raster``: ``Camera.raster()``)."""
    dx = raster[3] + raster[6] * u + raster[9] * v
    dy = raster[4] + raster[7] * u + raster[10] * v
    dz = raster[5] + raster[8] * u + raster[11] * v
    inv = 1.0 / math.sqrt(dx * dx + dy * dy + dz * dz)
    return dx * inv, dy * inv, dz * inv


@njit(inline="always")
def visible_point(raster, row, col, h, w, t):
    """The point at distance ``t`` (the depth buffer's value) along the primary ray of pixel
    (row, col) of an h x w raster, and the ray's unit direction: (px, py, pz, dx, dy, dz)."""
    dx, dy, dz = primary_dir(raster, 2.0 * (col + 0.5) / w - 1.0, 1.0 - 2.0 * (row + 0.5) / h)
    return raster[0] + t * dx, raster[1] + t * dy, raster[2] + t * dz, dx, dy, dz


def band_order(height: int, threads: int, band: int = 4) -> np.ndarray:
    """(n_bands,) int64 band indices ordered so that numba's equal contiguous split of the
    prange gives every thread every ``threads``-th band."""
    nb = (height + band - 1) // band
    return np.concatenate([np.arange(t, nb, threads) for t in range(threads)]).astype(np.int64)


@pjit
def visibility_kernel(acc, raster, bands, band, hits, depth):
    """Fill ``hits`` (H, W) int32 (sphere index, -1 for none) and ``depth`` (H, W) float64
    (distance from the eye along the unit ray) for the pixel-centre rays of an H x W raster."""
    h, w = hits.shape
    ex, ey, ez = raster[0], raster[1], raster[2]
    for bi in numba.prange(bands.shape[0]):
        b = bands[bi]
        for row in range(b * band, min((b + 1) * band, h)):
            v = 1.0 - 2.0 * (row + 0.5) / h
            for col in range(w):
                dx, dy, dz = primary_dir(raster, 2.0 * (col + 0.5) / w - 1.0, v)
                i, t = closest_hit(acc, ex, ey, ez, dx, dy, dz, math.inf, -1)
                hits[row, col] = i
                depth[row, col] = t


@pjit
def box_downsample(src, ss, out):
    """Average ss x ss blocks of ``src`` (H*ss, W*ss, 3) into ``out`` (H, W, 3)."""
    h, w = out.shape[0], out.shape[1]
    norm = 1.0 / (ss * ss)
    for row in numba.prange(h):
        for col in range(w):
            for c in range(3):
                acc = 0.0
                for sy in range(ss):
                    for sx in range(ss):
                        acc += src[row * ss + sy, col * ss + sx, c]
                out[row, col, c] = acc * norm
