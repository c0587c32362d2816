"""The CPU ray caster: one primary ray (or s x s) per pixel, rows spread over threads.

Rows are handed to threads in interleaved bands so that both threads get a fair share of
the expensive rows (a scene rarely covers the image evenly).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..accel import closest_hit
from ..config import njit, pjit
from ._phong import phong

SHADE_PHONG = 0
SHADE_PHONG_SHADOWS = 1


def band_order(height: int, threads: int, band: int = 4) -> np.ndarray:
    """(n_bands,) int64 band indices ordered so that numba's equal contiguous split of the
    prange gives every thread every ``threads``-th band."""
    nb = (height + band - 1) // band
    return np.concatenate([np.arange(t, nb, threads) for t in range(threads)]).astype(np.int64)


@njit
def primary_dir(raster, u, v):
    """Unit direction of the camera ray through normalised image coordinates (u, v) in [-1, 1]."""
    dx = raster[3] + raster[6] * u + raster[9] * v
    dy = raster[4] + raster[7] * u + raster[10] * v
    dz = raster[5] + raster[8] * u + raster[11] * v
    inv = 1.0 / math.sqrt(dx * dx + dy * dy + dz * dz)
    return dx * inv, dy * inv, dz * inv


@njit
def shade_sample(acc, raster, colors, background, shadows, params, light, u, v):
    """(r, g, b, particle index) seen along the camera ray through (u, v)."""
    ex, ey, ez = raster[0], raster[1], raster[2]
    dx, dy, dz = primary_dir(raster, u, v)
    i, t = closest_hit(acc, ex, ey, ez, dx, dy, dz, math.inf, -1)
    if i < 0:
        return background[0], background[1], background[2], -1
    px = ex + t * dx
    py = ey + t * dy
    pz = ez + t * dz
    rinv = 1.0 / acc.radii[i]
    nx = (px - acc.centers[i, 0]) * rinv
    ny = (py - acc.centers[i, 1]) * rinv
    nz = (pz - acc.centers[i, 2]) * rinv
    r, g, b = phong(acc, i, px, py, pz, nx, ny, nz, dx, dy, dz,
                    light[0], light[1], light[2], params[0], params[1], params[2], params[3],
                    shadows, colors[i, 0], colors[i, 1], colors[i, 2])
    return r, g, b, i


@pjit
def render_kernel(acc, raster, colors, background, shading, params, light, ss, bands, band,
                  image, hits):
    """Fill ``image`` (H, W, 3) float32 and ``hits`` (H, W) int32 (particle at pixel centre).

    raster: (12,) eye, forward, right*sx, up*sy (see Camera.raster). params: (4,) ka, kd, ks,
    shininess. light: (3,) unit direction towards the light. ss: supersampling factor
    (ss x ss samples on a regular sub-grid, box filter; ``hits`` from the central sample).
    """
    h, w = hits.shape
    shadows = shading == SHADE_PHONG_SHADOWS
    inv_ss = 1.0 / ss
    norm = 1.0 / (ss * ss)
    for bi in numba.prange(bands.shape[0]):
        b = bands[bi]
        for row in range(b * band, min((b + 1) * band, h)):
            for col in range(w):
                if ss == 1:
                    r, g, bl, i = shade_sample(acc, raster, colors, background, shadows, params,
                                               light, 2.0 * (col + 0.5) / w - 1.0,
                                               1.0 - 2.0 * (row + 0.5) / h)
                    image[row, col, 0] = r
                    image[row, col, 1] = g
                    image[row, col, 2] = bl
                    hits[row, col] = i
                    continue
                ar = 0.0
                ag = 0.0
                ab = 0.0
                for sy in range(ss):
                    v = 1.0 - 2.0 * (row + (sy + 0.5) * inv_ss) / h
                    for sx in range(ss):
                        u = 2.0 * (col + (sx + 0.5) * inv_ss) / w - 1.0
                        r, g, bl, i = shade_sample(acc, raster, colors, background, shadows,
                                                   params, light, u, v)
                        if sy == ss // 2 and sx == ss // 2:
                            hits[row, col] = i
                        ar += r
                        ag += g
                        ab += bl
                image[row, col, 0] = ar * norm
                image[row, col, 1] = ag * norm
                image[row, col, 2] = ab * norm
