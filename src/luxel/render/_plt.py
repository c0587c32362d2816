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

from .._sphere import EQUAL_AREA
from ..config import njit, pjit
from ._raycast import primary_dir

# Odd polynomial a * P(a^2) of degree 15 for atan(a), a in [0, 1] (iteratively reweighted
# least squares towards minimax): max error 3.7e-8 rad, i.e. < 1e-6 texel at 16 texels per pi.
_ATAN = (0.9999993356, -0.3332986083, 0.1994656587, -0.1390862988, 0.0964219693,
         -0.0559123099, 0.0218629406, -0.0040545613)
HALF_PI = 0.5 * math.pi
TWO_PI = 2.0 * math.pi


@njit
def atan2_fast(y, x):
    """atan2(y, x) in [-pi, pi] by a polynomial on [0, 1] and octant reduction.

    Written without branches (selects) and with Estrin's scheme for the polynomial: the
    Horner chain and the octant branches measured 11 ns per call, this ~4 ns.
    """
    ax = abs(x)
    ay = abs(y)
    a = min(ax, ay) / max(max(ax, ay), 1e-300)
    s = a * a
    s2 = s * s
    s4 = s2 * s2
    p = ((_ATAN[0] + _ATAN[1] * s) + s2 * (_ATAN[2] + _ATAN[3] * s)
         + s4 * ((_ATAN[4] + _ATAN[5] * s) + s2 * (_ATAN[6] + _ATAN[7] * s)))
    r = p * a
    r = HALF_PI - r if ay > ax else r
    r = math.pi - r if x < 0.0 else r
    return -r if y < 0.0 else r


@njit
def texcoord(nx, ny, nz, h, w, param):
    """(row, col) continuous texture coordinates of normal n (texel (i, j) covers
    [i, i+1) x [j, j+1)); equal to ``_sphere.normal_to_texcoord`` up to the arctangent's error.
    n must be a unit vector for the equal-area map; any length will do for lat-long."""
    if param == EQUAL_AREA:
        row = (1.0 - min(1.0, max(-1.0, nz))) * 0.5 * h
    else:
        row = atan2_fast(math.sqrt(nx * nx + ny * ny), nz) * (h / math.pi)
    phi = atan2_fast(ny, nx)
    if phi < 0.0:
        phi += TWO_PI
    return row, phi * (w / TWO_PI)


@njit
def bilinear_taps(nx, ny, nz, h, w, param):
    """Flat texel offsets (row * w + col) and weights of the four bilinear taps of normal n.

    Returns (o00, o01, o10, o11, w00, w01, w10, w11): rows i0 <= i1 clamped to [0, h-1],
    columns j0, j1 = j0 + 1 wrapped mod w.
    """
    row, col = texcoord(nx, ny, nz, h, w, param)
    y = row - 0.5
    x = col - 0.5
    fy0 = math.floor(y)
    fx0 = math.floor(x)
    fy = y - fy0
    fx = x - fx0
    i0 = int(fy0)
    j0 = int(fx0)
    i1 = i0 + 1
    i0 = min(max(i0, 0), h - 1)
    i1 = min(max(i1, 0), h - 1)
    # col is in [0, w], so j0 is in [-1, w]: wrap without an integer division (a 64-bit
    # modulo per tap measured as the single largest cost of the kernel).
    if j0 < 0:
        j0 += w
    elif j0 >= w:
        j0 -= w
    j1 = j0 + 1
    if j1 == w:
        j1 = 0
    return (i0 * w + j0, i0 * w + j1, i1 * w + j0, i1 * w + j1,
            (1.0 - fy) * (1.0 - fx), (1.0 - fy) * fx, fy * (1.0 - fx), fy * fx)


@njit
def _normal(raster, centers, i, u, v, t, param):
    """Normal of sphere i at the point seen at image coordinates (u, v) at distance t: the
    offset from the centre, normalised only for the equal-area map (the lat-long angles are
    ratios, so the scale drops out, and a division and a square root are saved)."""
    dx = raster[3] + raster[6] * u + raster[9] * v
    dy = raster[4] + raster[7] * u + raster[10] * v
    dz = raster[5] + raster[8] * u + raster[11] * v
    s = t / math.sqrt(dx * dx + dy * dy + dz * dz)
    nx = raster[0] + s * dx - centers[i, 0]
    ny = raster[1] + s * dy - centers[i, 1]
    nz = raster[2] + s * dz - centers[i, 2]
    if param == EQUAL_AREA:
        inv = 1.0 / math.sqrt(nx * nx + ny * ny + nz * nz)
        return nx * inv, ny * inv, nz * inv
    return nx, ny, nz


@pjit
def plt_raw_kernel(raster, hits, depth, centers, colors, background, tex, index, factor,
                   th, tw, param, bands, band, image):
    """``image`` (H, W, 3) = colour x T with T bilinear in ``tex`` (M, th*tw) (float32, or
    uint8 codes; T = code * factor), texture of particle i at row ``index[i]`` (-1: black)."""
    h, w = hits.shape
    for bi in numba.prange(bands.shape[0]):
        b = bands[bi]
        for row in range(b * band, min((b + 1) * band, h)):
            v = 1.0 - (row + 0.5) * (2.0 / h)
            for col in range(w):
                i = hits[row, col]
                if i < 0:
                    image[row, col, 0] = background[0]
                    image[row, col, 1] = background[1]
                    image[row, col, 2] = background[2]
                    continue
                k = index[i]
                t = 0.0
                if k >= 0:
                    nx, ny, nz = _normal(raster, centers, i, (col + 0.5) * (2.0 / w) - 1.0, v,
                                         depth[row, col], param)
                    o00, o01, o10, o11, w00, w01, w10, w11 = bilinear_taps(nx, ny, nz, th, tw, param)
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
        for row in range(b * band, min((b + 1) * band, h)):
            v = 1.0 - (row + 0.5) * (2.0 / h)
            for col in range(w):
                i = hits[row, col]
                if i < 0:
                    image[row, col, 0] = background[0]
                    image[row, col, 1] = background[1]
                    image[row, col, 2] = background[2]
                    continue
                m = index[i]
                t = 0.0
                if m >= 0:
                    nx, ny, nz = _normal(raster, centers, i, (col + 0.5) * (2.0 / w) - 1.0, v,
                                         depth[row, col], param)
                    o00, o01, o10, o11, w00, w01, w10, w11 = bilinear_taps(nx, ny, nz, th, tw, param)
                    t = (w00 * planes[o00, 0] + w01 * planes[o01, 0] + w10 * planes[o10, 0]
                         + w11 * planes[o11, 0])
                    for q in range(kk):
                        t += coef[m, q] * (w00 * planes[o00, q + 1] + w01 * planes[o01, q + 1]
                                           + w10 * planes[o10, q + 1] + w11 * planes[o11, q + 1])
                image[row, col, 0] = colors[i, 0] * t
                image[row, col, 1] = colors[i, 1] * t
                image[row, col, 2] = colors[i, 2] * t
