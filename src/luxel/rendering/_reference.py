"""Per-pixel Monte Carlo with the bake's lighting model: the ground truth for ``plt``.

At the visible point of each pixel (from the visibility pass) the kernel estimates
T = E / (pi L_ref) exactly as the bake does for a texel sample (``bake/_kernels.py``): a
cosine-weighted first direction, paths of up to ``bounces`` diffuse reflections of
reflectance ``albedo``, the sky term for escaping rays, the sun sampled at every vertex
(next-event estimation), a path from a point buried in an overlapping sphere receiving
nothing. Ambient occlusion is the special case of no bounces and no sun, with the occluder
distance limit.

Samples ``k0 <= k < k1`` of pixel p are keyed by (seed, p): the first direction takes point k
of a randomised Sobol' (0, m, 2)-net (digital shift per pixel), later bounces independent
uniforms; so the estimate after S samples does not depend on how the passes split them, nor
on the thread count.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .._rng import hash_key, uniform
from .._sphere import cosine_direction
from ..accel import any_hit, closest_hit
from .._sampling import sobol4_scrambled
from ..config import pjit
from ._rays import visible_point

MODEL_AO = 0
MODEL_DI = 1


@pjit
def reference_kernel(acc, raster, hits, depth, k0, k1, m_bits, table, seed, model, bounces,
                     albedo, sky_term, sun, sun_term, max_distance, bands, band, accum):
    """Add the samples k0..k1-1 of T at every visible point to ``accum`` (H, W) float64."""
    h, w = hits.shape
    centers = acc.centers
    radii = acc.radii
    sx, sy, sz = sun[0], sun[1], sun[2]
    inf = math.inf
    for bi in numba.prange(bands.shape[0]):
        b = bands[bi]
        for row in range(b * band, min((b + 1) * band, h)):
            for col in range(w):
                i0 = hits[row, col]
                if i0 < 0:
                    continue
                qx, qy, qz, _, _, _ = visible_point(raster, row, col, h, w, depth[row, col])
                nx0 = qx - centers[i0, 0]
                ny0 = qy - centers[i0, 1]
                nz0 = qz - centers[i0, 2]
                inv = 1.0 / math.sqrt(nx0 * nx0 + ny0 * ny0 + nz0 * nz0)
                nx0 *= inv
                ny0 *= inv
                nz0 *= inv
                key = hash_key(seed, row * w + col, 0x7E7E, 0)
                total = 0.0
                for k in range(k0, k1):
                    u0, u1, _, _ = sobol4_scrambled(table, key, k, m_bits)
                    kb = hash_key(key, k, 1, 0)
                    px, py, pz = qx, qy, qz
                    nx, ny, nz = nx0, ny0, nz0
                    cur = i0
                    beta = 1.0
                    if model == MODEL_AO:
                        lx, ly, lz = cosine_direction(nx, ny, nz, u0, u1)
                        if not any_hit(acc, px, py, pz, lx, ly, lz, max_distance, cur):
                            total += 1.0
                        continue
                    for d in range(bounces + 1):
                        if sun_term > 0.0:
                            ndots = nx * sx + ny * sy + nz * sz
                            if ndots > 0.0 and not any_hit(acc, px, py, pz, sx, sy, sz, inf, cur):
                                total += beta * sun_term * ndots
                        if d > 0:
                            u0 = uniform(kb, np.uint64(2 * d))
                            u1 = uniform(kb, np.uint64(2 * d + 1))
                        lx, ly, lz = cosine_direction(nx, ny, nz, u0, u1)
                        if d == bounces:
                            if not any_hit(acc, px, py, pz, lx, ly, lz, inf, cur):
                                total += beta * sky_term
                            break
                        hit, th = closest_hit(acc, px, py, pz, lx, ly, lz, inf, cur)
                        if hit < 0:
                            total += beta * sky_term
                            break
                        cx = np.float64(centers[hit, 0])
                        cy = np.float64(centers[hit, 1])
                        cz = np.float64(centers[hit, 2])
                        hr = np.float64(radii[hit])
                        ox = px - cx
                        oy = py - cy
                        oz = pz - cz
                        if ox * ox + oy * oy + oz * oz < hr * hr:
                            break  # the vertex lies inside an overlapping sphere: buried
                        beta *= albedo
                        px += th * lx
                        py += th * ly
                        pz += th * lz
                        nx = px - cx
                        ny = py - cy
                        nz = pz - cz
                        inv = 1.0 / math.sqrt(nx * nx + ny * ny + nz * nz)
                        nx *= inv
                        ny *= inv
                        nz *= inv
                        cur = hit
                accum[row, col] += total
