"""Phong shading kernels: the two-pass shader and the fused splat + Phong kernel.

``phong_kernel`` turns a visibility pass (``hits``, ``depth``: ``_rays.visibility_kernel``
or ``_raster.raster_visibility``) into colour, casting shadow rays where asked. Splitting
visibility and shading measured 2x faster than shading inside the traversal loop (188 -> 91
ms per 1024x1024 frame, one thread, 0.5M spheres): the inlined shadow traversal no longer
crowds the primary traversal's loop. Rows go to threads in interleaved bands so that both
threads get a fair share of the expensive rows.

With splatted visibility (the default) the two passes run band by band in one kernel,
``splat_phong``: the band is splatted (``_raster._raster_band``), then shaded by the same
thread with the same row code (``_phong_rows``) while its hits and depths are in cache.
"""

from __future__ import annotations

import numba
import numpy as np

from ..config import njit, pjit
from ._phong import phong
from ._raster import _raster_band
from ._rays import visible_point

SHADE_PHONG = 0
SHADE_PHONG_SHADOWS = 1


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
