"""The CPU ray caster, in two passes over the image.

1. ``visibility_kernel``: one primary ray per sample, nearest sphere and distance
   (``hits``, ``depth``). A tight loop that is only traversal.
2. A shading kernel (``phong_kernel``) that turns (hits, depth) into colour, casting shadow
   rays where asked. Later shading models (PLT lookup) reuse pass 1 unchanged.

Splitting the passes measured 2x faster than shading inside the traversal loop (188 -> 91
ms per 1024x1024 frame, one thread, 0.5M spheres): the inlined shadow traversal no longer
crowds the primary traversal's loop. Rows go to threads in interleaved bands so that both
threads get a fair share of the expensive rows.

With splatted visibility (the default) the two passes run band by band in one kernel,
``splat_phong``: the band is splatted (``_raster._raster_band``), then shaded by the same
thread with the same row code (``_phong_rows``) while its hits and depths are in cache.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..accel import closest_hit
from ..config import njit, pjit
from ._phong import phong
from ._raster import _raster_band
from ._rays import primary_dir, visible_point

SHADE_PHONG = 0
SHADE_PHONG_SHADOWS = 1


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


@njit(inline="always")
def _phong_rows(acc, raster, hits, depth, colors, background, shading, params, light, r0, r1,
                image):
    """Shade rows r0..r1-1 of (hits, depth) with Phong (+ shadow rays) into ``image``."""
    h, w = hits.shape
    shadows = shading == SHADE_PHONG_SHADOWS
    ka, kd, ks, sh = params[0], params[1], params[2], params[3]
    lx, ly, lz = light[0], light[1], light[2]
    centers = acc.centers
    radii = acc.radii
    for row in range(r0, r1):
        for col in range(w):
            i = hits[row, col]
            if i < 0:
                image[row, col, 0] = background[0]
                image[row, col, 1] = background[1]
                image[row, col, 2] = background[2]
                continue
            px, py, pz, dx, dy, dz = visible_point(raster, row, col, h, w, depth[row, col])
            rinv = 1.0 / np.float64(radii[i])
            nx = (px - centers[i, 0]) * rinv
            ny = (py - centers[i, 1]) * rinv
            nz = (pz - centers[i, 2]) * rinv
            r, g, bl = phong(acc, i, px, py, pz, nx, ny, nz, dx, dy, dz, lx, ly, lz,
                             ka, kd, ks, sh, shadows, colors[i, 0], colors[i, 1], colors[i, 2])
            image[row, col, 0] = r
            image[row, col, 1] = g
            image[row, col, 2] = bl


@pjit
def phong_kernel(acc, raster, hits, depth, colors, background, shading, params, light, bands,
                 band, image):
    """Shade every sample of (hits, depth) with Phong (+ shadow rays) into ``image`` (H, W, 3)."""
    h = hits.shape[0]
    for bi in numba.prange(bands.shape[0]):
        b = bands[bi]
        _phong_rows(acc, raster, hits, depth, colors, background, shading, params, light,
                    b * band, min((b + 1) * band, h), image)


@pjit
def splat_phong(b, raster, rect, near, bstart, items, order, band, hits, depth, acc, colors,
                background, shading, params, light, image):
    """Splat each band (``_raster.prepare``'s ``Splat``) and shade it with Phong at once, as
    ``splat_plt_raw`` does for PLTs: the image of ``raster_visibility`` then
    ``phong_kernel``, bit for bit (measured 2-8% faster: the band's hits and depths are
    still in cache, and a thread's shadow rays start from one 64-row band)."""
    h = hits.shape[0]
    none = np.empty((3, 0, 0), np.float32)
    for oi in numba.prange(order.shape[0]):
        q = order[oi]
        _raster_band(b, raster, rect, near, bstart, items, q, band, hits, depth, none)
        _phong_rows(acc, raster, hits, depth, colors, background, shading, params, light,
                    q * band, min((q + 1) * band, h), image)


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
