"""PLT shading kernels: the visible point's texture coordinates, a bilinear lookup, colour x T.

No secondary rays: the global illumination was baked into the textures. One kernel per
representation, so each compiles to a tight loop without run-time dispatch:

* ``plt_raw_kernel``: a texture per particle (float32 T, or the store's uint8 codes times a
  factor), rows looked up through an (N,) index (-1: a culled, all-black texture);
* ``plt_vq_kernel``: the particle's codeword in a codebook;
* ``plt_pca_kernel``: mean + sum_k c_k basis_k, with the K+1 planes interleaved per texel so
  that a bilinear tap reads one contiguous run of K+1 floats.

Texture coordinates follow DESIGN.md (and ``_sphere.normal_to_texcoord``): row from the polar
angle (lat-long) or from z (equal-area), column from the azimuth; bilinear with texel centres
at +0.5, wrapping in phi and clamping in theta. The angles use a polynomial arctangent
(max error 4e-8 rad, tested) instead of libm's ``atan2``/``acos``, which cost several times
more than the rest of the shading.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# The lookup's geometry lives in _sphere (the bake's gather reads textures too); re-exported.
from .._sphere import (EQUAL_AREA, TWO_PI, _taps, atan2_fast, bilinear_taps,  # noqa: F401
                       texcoord)
from .._intrinsics import prefetch
from ..config import njit, pjit
from ._raycast import primary_dir


@njit(inline="always")
def row_offsets(raster, hits, depth, centers, row, cols, a, b, c):
    """The foreground pixels of one image row: their columns to ``cols[:m]`` and the visible
    point's offset from its sphere's centre to ``a, b, c[:m]`` (unnormalised); returns m."""
    h, w = hits.shape
    v = 1.0 - (row + 0.5) * (2.0 / h)
    m = 0
    for col in range(w):
        if hits[row, col] >= 0:
            cols[m] = col
            m += 1
    for q in range(m):
        col = cols[q]
        i = hits[row, col]
        u = (col + 0.5) * (2.0 / w) - 1.0
        dx = raster[3] + raster[6] * u + raster[9] * v
        dy = raster[4] + raster[7] * u + raster[10] * v
        dz = raster[5] + raster[8] * u + raster[11] * v
        s = depth[row, col] / math.sqrt(dx * dx + dy * dy + dz * dz)
        # The offset from the centre: the lat-long angles are ratios, so it needs no
        # normalising (a division and a square root saved).
        a[q] = raster[0] + s * dx - centers[i, 0]
        b[q] = raster[1] + s * dy - centers[i, 1]
        c[q] = raster[2] + s * dz - centers[i, 2]
    return m


@njit
def _row_coords(raster, hits, depth, centers, row, th, tw, param, cols, a, b, c):
    """Texture coordinates of the foreground pixels of one image row.

    Writes their columns to ``cols[:m]`` and their continuous (row, col) texture coordinates
    (see :func:`texcoord`) to ``a[:m]``, ``b[:m]`` (``c`` is scratch); returns m. Three loops
    over compacted arrays instead of one over pixels: the last one (the two arctangents) has
    no gathers and no branches, and LLVM vectorises it (measured 1.6x on the whole kernel).
    """
    m = row_offsets(raster, hits, depth, centers, row, cols, a, b, c)
    if param == EQUAL_AREA:
        for q in range(m):
            x = a[q]
            y = b[q]
            z = c[q]
            zn = z / math.sqrt(x * x + y * y + z * z)
            phi = atan2_fast(y, x)
            phi = phi + TWO_PI if phi < 0.0 else phi
            a[q] = (1.0 - min(1.0, max(-1.0, zn))) * 0.5 * th
            b[q] = phi * (tw / TWO_PI)
    else:
        for q in range(m):
            x = a[q]
            y = b[q]
            z = c[q]
            theta = atan2_fast(math.sqrt(x * x + y * y), z)
            phi = atan2_fast(y, x)
            phi = phi + TWO_PI if phi < 0.0 else phi
            a[q] = theta * (th / math.pi)
            b[q] = phi * (tw / TWO_PI)
    return m


@njit(inline="always")
def _prefetch_row(hits, row, index, rows, colors, centers):
    """Start loading what the lookups of one image row will read: for each run of pixels of
    one particle i, its colour and centre and every cache line of ``rows[index[i]]`` (its
    texture, or its PCA coefficients). Issued before the row's geometry, so the loads
    overlap that arithmetic instead of each waiting on the one before in the lookup loop."""
    step = max(1, 64 // rows.itemsize)
    n = rows.shape[1]
    last = -1
    for col in range(hits.shape[1]):
        i = hits[row, col]
        if i >= 0 and i != last:
            last = i
            prefetch(colors, i, 0)
            prefetch(centers, i, 0)
            k = index[i]
            if k >= 0:
                for o in range(0, n, step):
                    prefetch(rows, k, o)


@njit
def _background_row(hits, row, background, image):
    for col in range(hits.shape[1]):
        if hits[row, col] < 0:
            image[row, col, 0] = background[0]
            image[row, col, 1] = background[1]
            image[row, col, 2] = background[2]


@pjit
def plt_raw_kernel(raster, hits, depth, centers, colors, background, tex, index, factor,
                   th, tw, param, bands, band, image):
    """``image`` (H, W, 3) = colour x T with T bilinear in ``tex`` (M, th*tw) (float32, or
    uint8 codes; T = code * factor), texture of particle i at row ``index[i]`` (-1: black)."""
    h, w = hits.shape
    for bi in numba.prange(bands.shape[0]):
        b = bands[bi]
        cols = np.empty(w, np.int64)
        rr = np.empty(w)
        cc = np.empty(w)
        sc = np.empty(w)
        for row in range(b * band, min((b + 1) * band, h)):
            _prefetch_row(hits, row, index, tex, colors, centers)
            _background_row(hits, row, background, image)
            m = _row_coords(raster, hits, depth, centers, row, th, tw, param, cols, rr, cc, sc)
            for q in range(m):
                col = cols[q]
                i = hits[row, col]
                k = index[i]
                t = 0.0
                if k >= 0:
                    o00, o01, o10, o11, w00, w01, w10, w11 = _taps(rr[q], cc[q], th, tw)
                    t = (w00 * tex[k, o00] + w01 * tex[k, o01] + w10 * tex[k, o10]
                         + w11 * tex[k, o11]) * factor
                image[row, col, 0] = colors[i, 0] * t
                image[row, col, 1] = colors[i, 1] * t
                image[row, col, 2] = colors[i, 2] * t


@pjit
def plt_pca_kernel(raster, hits, depth, centers, colors, background, planes, coef, index,
                   th, tw, param, bands, band, image):
    """``image`` = colour x T, T = bilinear(mean) + sum_k c_k bilinear(basis_k).

    ``planes`` (th*tw, K+1) float32: per texel the mean then the K basis values;
    ``coef`` (M, K) float32 dequantised coefficients, row ``index[i]`` (-1: black)."""
    h, w = hits.shape
    kk = coef.shape[1]
    for bi in numba.prange(bands.shape[0]):
        b = bands[bi]
        cols = np.empty(w, np.int64)
        rr = np.empty(w)
        cc = np.empty(w)
        sc = np.empty(w)
        for row in range(b * band, min((b + 1) * band, h)):
            _prefetch_row(hits, row, index, coef, colors, centers)
            _background_row(hits, row, background, image)
            m = _row_coords(raster, hits, depth, centers, row, th, tw, param, cols, rr, cc, sc)
            for q in range(m):
                col = cols[q]
                i = hits[row, col]
                mi = index[i]
                t = 0.0
                if mi >= 0:
                    o00, o01, o10, o11, w00, w01, w10, w11 = _taps(rr[q], cc[q], th, tw)
                    t = (w00 * planes[o00, 0] + w01 * planes[o01, 0] + w10 * planes[o10, 0]
                         + w11 * planes[o11, 0])
                    for p in range(kk):
                        t += coef[mi, p] * (w00 * planes[o00, p + 1] + w01 * planes[o01, p + 1]
                                            + w10 * planes[o10, p + 1] + w11 * planes[o11, p + 1])
                image[row, col, 0] = colors[i, 0] * t
                image[row, col, 1] = colors[i, 1] * t
                image[row, col, 2] = colors[i, 2] * t
