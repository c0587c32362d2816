"""Bake kernels: one chunk of particles -> their textures. Pure functions of their inputs.

Work is spread over (particle, texel) pairs, so a chunk of 4096 particles is ~1M independent
items for numba's threads; every texel's samples are keyed by (seed, particle, texel, sample),
so the result does not depend on the thread count or the chunk size.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .._rng import hash_key, uniform
from .._sphere import cosine_direction, texel_normal
from ..accel import any_hit, closest_hit
from ..config import njit, pjit
from ._sampling import sobol4_scrambled

SAMPLER_SOBOL = 0
SAMPLER_RANDOM = 1


@njit
def _sample4(table, key, k, sampler, m):
    if sampler == SAMPLER_SOBOL:
        return sobol4_scrambled(table, key, k, m)
    base = np.uint64(4 * k)
    return (uniform(key, base), uniform(key, base + np.uint64(1)),
            uniform(key, base + np.uint64(2)), uniform(key, base + np.uint64(3)))


@pjit
def ao_chunk(acc, start, stop, h, w, param, samples, seed, sampler, max_distance, sobol_v, out):
    """Ambient occlusion textures of particles [start, stop) into ``out`` (stop-start, h, w) f32.

    T = fraction of cosine-weighted directions from uniformly spread points of the texel
    whose ray meets no other sphere within ``max_distance``. Returns the number of rays.
    """
    centers = acc.centers
    radii = acc.radii
    ntex = h * w
    m = stop - start
    m_bits = 0
    while (1 << m_bits) < samples:
        m_bits += 1
    for q in numba.prange(m * ntex):
        p = start + q // ntex
        t = q % ntex
        i = t // w
        j = t % w
        cx = np.float64(centers[p, 0])
        cy = np.float64(centers[p, 1])
        cz = np.float64(centers[p, 2])
        r = np.float64(radii[p])
        key = hash_key(seed, p, t, 0)
        seen = 0
        for k in range(samples):
            u0, u1, u2, u3 = _sample4(sobol_v, key, k, sampler, m_bits)
            nx, ny, nz = texel_normal(i, j, h, w, param, u0, u1)
            dx, dy, dz = cosine_direction(nx, ny, nz, u2, u3)
            if not any_hit(acc, cx + r * nx, cy + r * ny, cz + r * nz, dx, dy, dz,
                           max_distance, p):
                seen += 1
        out[q // ntex, i, j] = seen / samples
    return m * ntex * samples


@pjit
def di_chunk(acc, start, stop, h, w, param, samples, seed, sampler, bounces, albedo,
             sky_term, sun, sun_term, sobol_v, out, rays):
    """Diffuse interreflection textures of particles [start, stop) into ``out``.

    Per sample one path: from a point of the texel, cosine-weighted directions, up to
    ``bounces`` diffuse reflections of reflectance ``albedo``; an escaping ray adds
    ``sky_term`` (sky radiance / L_ref) times the path throughput; with ``sun_term`` > 0 the sun
    (unit direction ``sun``) is sampled at every vertex, adding sun_term * max(n.s, 0) * V.
    A point inside another (overlapping) sphere receives no light. ``rays`` ((stop-start)*h*w,)
    gets the number of rays traced per texel.
    """
    centers = acc.centers
    radii = acc.radii
    ntex = h * w
    m = stop - start
    m_bits = 0
    while (1 << m_bits) < samples:
        m_bits += 1
    sx, sy, sz = sun[0], sun[1], sun[2]
    for q in numba.prange(m * ntex):
        p = start + q // ntex
        t = q % ntex
        i = t // w
        j = t % w
        key = hash_key(seed, p, t, 0)
        total = 0.0
        nrays = 0
        for k in range(samples):
            u0, u1, u2, u3 = _sample4(sobol_v, key, k, sampler, m_bits)
            nx, ny, nz = texel_normal(i, j, h, w, param, u0, u1)
            cur = p
            r = np.float64(radii[p])
            px = np.float64(centers[p, 0]) + r * nx
            py = np.float64(centers[p, 1]) + r * ny
            pz = np.float64(centers[p, 2]) + r * nz
            beta = 1.0
            pkey = hash_key(seed, p, t, k + 1)
            for d in range(bounces + 1):
                if sun_term > 0.0:
                    ndots = nx * sx + ny * sy + nz * sz
                    if ndots > 0.0:
                        nrays += 1
                        if not any_hit(acc, px, py, pz, sx, sy, sz, math.inf, cur):
                            total += beta * sun_term * ndots
                if d == 0:
                    dx, dy, dz = cosine_direction(nx, ny, nz, u2, u3)
                else:
                    e0 = uniform(pkey, np.uint64(2 * d))
                    e1 = uniform(pkey, np.uint64(2 * d + 1))
                    dx, dy, dz = cosine_direction(nx, ny, nz, e0, e1)
                nrays += 1
                hit, th = closest_hit(acc, px, py, pz, dx, dy, dz, math.inf, cur)
                if hit < 0:
                    total += beta * sky_term
                    break
                hx = np.float64(centers[hit, 0])
                hy = np.float64(centers[hit, 1])
                hz = np.float64(centers[hit, 2])
                hr = np.float64(radii[hit])
                ox = px - hx
                oy = py - hy
                oz = pz - hz
                if ox * ox + oy * oy + oz * oz < hr * hr:
                    break  # the ray started inside an overlapping sphere: a buried point
                if d == bounces:
                    break
                beta *= albedo
                px += th * dx
                py += th * dy
                pz += th * dz
                inv = 1.0 / hr
                nx = (px - hx) * inv
                ny = (py - hy) * inv
                nz = (pz - hz) * inv
                nn = 1.0 / math.sqrt(nx * nx + ny * ny + nz * nz)
                nx *= nn
                ny *= nn
                nz *= nn
                cur = hit
        out[q // ntex, i, j] = total / samples
        rays[q] = nrays
