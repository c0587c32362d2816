"""Bake kernels: one chunk of particles -> their textures. Pure functions of their inputs.

Work is spread over the particles of a chunk. Each particle draws one randomised set of S
sample points (keyed by seed and particle index) that all of its texels share: the sample's
position inside a texel and its local direction are then table lookups and a rotation, not
trigonometry per sample (measured: 46 -> ~15 ns of sampling and geometry per sample). Every
texel is still an unbiased estimate (the set is randomised per particle), and the result does
not depend on the thread count or the chunk size.

Secondary rays test the origin particle's nearest neighbours first (``_neighbour_rays``) and
walk the acceleration structure only when no neighbour settles the query.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from typing import NamedTuple

from .._rng import hash_key, uniform
from .._sampling import sobol4_scrambled
from .._sphere import bilinear_taps, onb, row_z_bounds
from ..accel import any_hit
from ..config import njit, pjit
from ._buried import fit_buried, whole_buried
from ._denoise import shrink
from ._neighbour_rays import BURIED, INSIDE, nb_query, nearest, sun_visible


class Sampling(NamedTuple):
    """How a chunk kernel samples: textures ``h`` x ``w`` in parametrization ``param`` (the
    code of ``_sphere.PARAMETRIZATIONS``), ``samples`` per texel keyed by ``seed``, drawn
    by ``sampler`` (SAMPLER_SOBOL or SAMPLER_RANDOM) from ``table`` ((S, 4) uint32, the
    first S Sobol' points)."""

    h: int
    w: int
    param: int
    samples: int
    seed: int
    sampler: int
    table: np.ndarray


class Light(NamedTuple):
    """The diffuse interreflection's light and surfaces for the kernels: ``bounces``
    reflections of reflectance ``albedo``; ``sky_term`` = sky radiance / L_ref; ``sun`` (3,)
    float64 unit direction towards the sun, ``sun_term`` = E_sun / (pi L_ref), 0 without
    a sun."""

    bounces: int
    albedo: float
    sky_term: float
    sun: np.ndarray
    sun_term: float


SAMPLER_SOBOL = 0
SAMPLER_RANDOM = 1
TWO_PI = 2.0 * math.pi


@njit
def _sample4(table, key, k, sampler, m):
    if sampler == SAMPLER_SOBOL:
        return sobol4_scrambled(table, key, k, m)
    base = np.uint64(4 * k)
    return (uniform(key, base), uniform(key, base + np.uint64(1)),
            uniform(key, base + np.uint64(2)), uniform(key, base + np.uint64(3)))


@njit
def _pattern(table, key, samples, sampler, m_bits, w):
    """Per-particle sample tables: (S, 7) float64 of u0, cos/sin of the azimuth offset inside
    a texel column, the local cosine-weighted direction (lx, ly, lz), and u1 (the azimuth
    offset as a fraction of the column: columns 0 and 6 are the sample's place in its texel).

    The direction takes Sobol' dimensions 0-1, the only pair that is a (0, m, 2)-net (every
    elementary box holds one point); the position in the texel, which matters less, takes
    dimensions 2-3 (a (1, m, 2)-net).
    """
    pat = np.empty((samples, 7))
    for k in range(samples):
        u2, u3, u0, u1 = _sample4(table, key, k, sampler, m_bits)
        a = TWO_PI * u1 / w
        rr = math.sqrt(u2)
        b = TWO_PI * u3
        pat[k, 0] = u0
        pat[k, 1] = math.cos(a)
        pat[k, 2] = math.sin(a)
        pat[k, 3] = rr * math.cos(b)
        pat[k, 4] = rr * math.sin(b)
        pat[k, 5] = math.sqrt(max(0.0, 1.0 - u2))
        pat[k, 6] = u1
    return pat


@njit
def _bounce_dirs(key, samples, bounces):
    """(max(bounces, 1), S, 3) local cosine-weighted directions for bounce vertices 1..B,
    independent uniforms per depth (stratifying them with Sobol' pairs measured no better)."""
    out = np.empty((max(bounces, 1), samples, 3))
    for d in range(bounces):
        kd = hash_key(key, d + 1, 0x5BD1E995, 0)
        for k in range(samples):
            u2 = uniform(kd, np.uint64(2 * k))
            u3 = uniform(kd, np.uint64(2 * k + 1))
            rr = math.sqrt(u2)
            b = TWO_PI * u3
            out[d, k, 0] = rr * math.cos(b)
            out[d, k, 1] = rr * math.sin(b)
            out[d, k, 2] = math.sqrt(max(0.0, 1.0 - u2))
    return out


@njit(inline="always")
def _pattern_normal(pat, k, zt, zb, c0, s0):
    """Unit normal of sample k of the particle's pattern in the texel whose row spans
    z in [zb, zt] and whose column starts at azimuth (cos, sin) = (c0, s0)."""
    nz = zt + (zb - zt) * pat[k, 0]
    sxy = math.sqrt(max(0.0, 1.0 - nz * nz))
    nx = sxy * (c0 * pat[k, 1] - s0 * pat[k, 2])
    ny = sxy * (s0 * pat[k, 1] + c0 * pat[k, 2])
    return nx, ny, nz


@njit(inline="always")
def _to_world(lx, ly, lz, nx, ny, nz):
    """The local direction (lx, ly, lz) (z along n) in world coordinates."""
    tx, ty, tz, bx, by, bz = onb(nx, ny, nz)
    return (lx * tx + ly * bx + lz * nx, lx * ty + ly * by + lz * ny,
            lx * tz + ly * bz + lz * nz)


@njit
def _m_bits(samples):
    m = 0
    while (1 << m) < samples:
        m += 1
    return m


@njit(inline="always")
def _finish_texel(out, pi, i, j, total, visible, samples):
    """The plain mean of a texel's visible samples (exactly the old ``total / samples`` when
    none is buried; 0 when all are)."""
    if visible == samples:
        out[pi, i, j] = total / samples
    elif visible > 0:
        out[pi, i, j] = total / visible
    else:
        out[pi, i, j] = 0.0


@pjit
def ao_chunk(acc, nb, start, stop, smp, max_distance, out, counts, lam, kappa):
    """Ambient occlusion textures of particles [start, stop) into ``out`` (stop-start, h, w) f32.

    T = fraction of cosine-weighted directions from area-uniform points of the texel whose
    ray meets no other sphere within ``max_distance``; samples inside an overlapping sphere
    (buried) are left out, and the texels holding them refitted (``_buried``). ``nb``: the
    frame's ``Neighbours``; ``smp``: :class:`Sampling` (its table has at least max(counts)
    rows); ``counts`` (stop-start,) int64: samples per texel of each particle (the first
    counts[p] points of the particle's Sobol' set: a particle baked with S samples gets the
    bits of a bake with S samples everywhere); ``lam`` (stop-start,) float64: the refit's
    curvature weight per particle; ``kappa`` (stop-start,) float64: the texel-space shrinkage
    of each particle (``_denoise``; 0: none). Returns the number of rays.
    """
    nbs, ndx, ndy, ndz, nr = nb.start, nb.dx, nb.dy, nb.dz, nb.r
    h, w, param, _samples, seed, sampler, table = smp
    centers = acc.centers
    radii = acc.radii
    m = stop - start
    nrays = 0
    for pi in numba.prange(m):
        p = start + pi
        cx = np.float64(centers[p, 0])
        cy = np.float64(centers[p, 1])
        cz = np.float64(centers[p, 2])
        r = np.float64(radii[p])
        s_ = nbs[p]
        e_ = nbs[p + 1]
        if whole_buried(ndx, ndy, ndz, nr, s_, e_, r):
            out[pi] = 0.0
            continue
        samples = counts[pi]
        pat = _pattern(table, hash_key(seed, p, 0, 0), samples, sampler, _m_bits(samples), w)
        vals = np.empty((h, w, samples), np.float32)
        free = np.zeros((h, w), np.bool_)
        nbur = 0
        for i in range(h):
            zt, zb = row_z_bounds(i, h, param)
            for j in range(w):
                c0 = math.cos(TWO_PI * j / w)
                s0 = math.sin(TWO_PI * j / w)
                seen = 0
                vis = 0
                for k in range(samples):
                    nx, ny, nz = _pattern_normal(pat, k, zt, zb, c0, s0)
                    dx, dy, dz = _to_world(pat[k, 3], pat[k, 4], pat[k, 5], nx, ny, nz)
                    ox = r * nx
                    oy = r * ny
                    oz = r * nz
                    q = nb_query(ndx, ndy, ndz, nr, s_, e_, ox, oy, oz, dx, dy, dz,
                                 max_distance)
                    if q == INSIDE:
                        vals[i, j, k] = -1.0
                        nbur += 1
                        continue
                    vis += 1
                    vals[i, j, k] = 0.0
                    if q == 0 and not any_hit(acc, cx + ox, cy + oy, cz + oz, dx, dy, dz,
                                              max_distance, p):
                        seen += 1
                        vals[i, j, k] = 1.0
                nrays += vis
                free[i, j] = vis < samples
                _finish_texel(out, pi, i, j, seen, vis, samples)
        # Shrink first, so that the refit of the buried texels leans on the shrunk values of
        # their clear neighbours (the shrinkage leaves buried texels out of every blur).
        shrink(out[pi], free, samples, kappa[pi], 1.0)
        if nbur > 0:
            fit_buried(pat[:, ::6], vals, h, w, param, lam[pi], out[pi])
    return nrays


@pjit
def di_chunk(acc, nb, start, stop, smp, light, out, rays, counts, lam, kappa, scale):
    """Diffuse interreflection textures of particles [start, stop) into ``out``
    (stop-start, h, w) float32 (``nb``: the frame's ``Neighbours``; ``smp``:
    :class:`Sampling`; ``light``: :class:`Light`).

    Per sample one path: from a point of the texel, cosine-weighted directions, up to
    ``bounces`` diffuse reflections of reflectance ``albedo``; an escaping ray adds
    ``sky_term`` (sky radiance / L_ref) times the path throughput; with ``sun_term`` > 0 the
    sun (unit direction ``sun``) is sampled at every vertex, adding sun_term * max(n.s, 0) * V.
    A sample inside another (overlapping) sphere is buried: left out, and the texels holding
    such samples refitted (``_buried``). ``rays`` (stop-start,) gets the number of rays traced
    per particle. Per particle (arrays of stop-start): ``counts`` int64, its samples per texel
    (the first counts[p] points of its Sobol' set, so that a particle baked with S gets the
    bits of a bake with S everywhere; ``smp.table`` has at least max(counts) rows); ``lam``
    float64, the refit's curvature weight; ``kappa`` float64, the texel-space shrinkage
    (``_denoise``, values up to ``scale``; 0: none).
    """
    nbs, nbi, ndx, ndy, ndz, nr = nb.start, nb.items, nb.dx, nb.dy, nb.dz, nb.r
    complete, reach = nb.complete, nb.reach
    h, w, param, _samples, seed, sampler, table = smp
    bounces, albedo, sky_term, sun, sun_term = light
    centers = acc.centers
    radii = acc.radii
    m = stop - start
    sx, sy, sz = sun[0], sun[1], sun[2]
    inf = math.inf
    for pi in numba.prange(m):
        p = start + pi
        r0 = np.float64(radii[p])
        if whole_buried(ndx, ndy, ndz, nr, nbs[p], nbs[p + 1], r0):
            out[pi] = 0.0
            rays[pi] = 0
            continue
        key = hash_key(seed, p, 0, 0)
        samples = counts[pi]
        pat = _pattern(table, key, samples, sampler, _m_bits(samples), w)
        bdir = _bounce_dirs(key, samples, bounces)
        vals = np.empty((h, w, samples), np.float32)
        free = np.zeros((h, w), np.bool_)
        nbur = 0
        nrays = 0
        for i in range(h):
            zt, zb = row_z_bounds(i, h, param)
            for j in range(w):
                c0 = math.cos(TWO_PI * j / w)
                s0 = math.sin(TWO_PI * j / w)
                total = 0.0
                vis = 0
                for k in range(samples):
                    nx, ny, nz = _pattern_normal(pat, k, zt, zb, c0, s0)
                    lx = pat[k, 3]
                    ly = pat[k, 4]
                    lz = pat[k, 5]
                    cur = p
                    rc = r0
                    beta = 1.0
                    # This sample's value (total gets the same terms in the old order, so
                    # that a texel without buried samples keeps its bits).
                    val = 0.0
                    buried = False
                    for d in range(bounces + 1):
                        # o: the vertex relative to the centre of the sphere it lies on.
                        ox = rc * nx
                        oy = rc * ny
                        oz = rc * nz
                        if sun_term > 0.0:
                            ndots = nx * sx + ny * sy + nz * sz
                            if ndots > 0.0:
                                nrays += 1
                                if sun_visible(acc, ndx, ndy, ndz, nr, nbs, cur, ox, oy, oz,
                                                sx, sy, sz):
                                    total += beta * sun_term * ndots
                                    val += beta * sun_term * ndots
                        if d > 0:
                            lx = bdir[d - 1, k, 0]
                            ly = bdir[d - 1, k, 1]
                            lz = bdir[d - 1, k, 2]
                        dx, dy, dz = _to_world(lx, ly, lz, nx, ny, nz)
                        nrays += 1
                        if d == bounces:
                            # The last ray only has to tell sky from not-sky: any hit will do.
                            q = nb_query(ndx, ndy, ndz, nr, nbs[cur], nbs[cur + 1],
                                         ox, oy, oz, dx, dy, dz, inf)
                            if q == INSIDE:
                                buried = d == 0
                            elif q == 0:
                                if not any_hit(acc, np.float64(centers[cur, 0]) + ox,
                                               np.float64(centers[cur, 1]) + oy,
                                               np.float64(centers[cur, 2]) + oz,
                                               dx, dy, dz, inf, cur):
                                    total += beta * sky_term
                                    val += beta * sky_term
                            break
                        hit, th = nearest(acc, nbs, nbi, ndx, ndy, ndz, nr, complete, reach,
                                           cur, ox, oy, oz, dx, dy, dz)
                        if hit == BURIED:
                            buried = d == 0
                            break
                        if hit < 0:
                            total += beta * sky_term
                            val += beta * sky_term
                            break
                        # Hit point relative to the hit sphere's centre (small numbers).
                        hx = np.float64(centers[cur, 0]) - np.float64(centers[hit, 0]) + ox
                        hy = np.float64(centers[cur, 1]) - np.float64(centers[hit, 1]) + oy
                        hz = np.float64(centers[cur, 2]) - np.float64(centers[hit, 2]) + oz
                        hr = np.float64(radii[hit])
                        if hx * hx + hy * hy + hz * hz < hr * hr:
                            buried = d == 0  # the ray started inside an overlapping sphere
                            break
                        beta *= albedo
                        hx += th * dx
                        hy += th * dy
                        hz += th * dz
                        inv = 1.0 / math.sqrt(hx * hx + hy * hy + hz * hz)
                        nx = hx * inv
                        ny = hy * inv
                        nz = hz * inv
                        cur = hit
                        rc = hr
                    if buried:
                        # Nothing was added for it (its sun ray was blocked by the sphere it
                        # is in): leave it out of the texel.
                        vals[i, j, k] = -1.0
                        nbur += 1
                    else:
                        vals[i, j, k] = val
                        vis += 1
                free[i, j] = vis < samples
                _finish_texel(out, pi, i, j, total, vis, samples)
        shrink(out[pi], free, samples, kappa[pi], scale)
        if nbur > 0:
            fit_buried(pat[:, ::6], vals, h, w, param, lam[pi], out[pi])
        rays[pi] = nrays


@pjit
def gather_chunk(acc, nb, start, stop, smp, light, t_prev, out, rays, counts, lam, kappa,
                 scale):
    """B-bounce textures of particles [start, stop) from a (B-1)-bounce bake ``t_prev``.

    T_B(x) = direct(x) + albedo * E_w[T_{B-1}(y(x, w))]: per sample one nearest-hit ray from
    a point x of the texel (the same sample pattern as ``di_chunk``) along a cosine-weighted
    direction w; it adds ``sky_term`` when it escapes, else albedo x the bilinear lookup of
    ``t_prev`` (N, h, w) float32 of the sphere hit, at the hit point y, in the bake's
    parametrization. With ``sun_term`` > 0 a shadow ray from x adds sun_term * max(n.s, 0)
    when unblocked (the sun-lit part of later bounces is in ``t_prev``). A sample inside
    another (overlapping) sphere is buried: left out, and the texels holding such samples
    refitted (``_buried``). ``rays`` (stop-start,) gets the rays. ``nb``, ``smp``, ``light``,
    ``counts``, ``lam``, ``kappa``, ``scale``: as :func:`di_chunk` (``light.bounces`` is not
    used: the bounces beyond the first are in ``t_prev``).
    """
    nbs, nbi, ndx, ndy, ndz, nr = nb.start, nb.items, nb.dx, nb.dy, nb.dz, nb.r
    complete, reach = nb.complete, nb.reach
    h, w, param, _samples, seed, sampler, table = smp
    albedo, sky_term, sun, sun_term = light.albedo, light.sky_term, light.sun, light.sun_term
    centers = acc.centers
    radii = acc.radii
    m = stop - start
    sx, sy, sz = sun[0], sun[1], sun[2]
    for pi in numba.prange(m):
        p = start + pi
        r0 = np.float64(radii[p])
        if whole_buried(ndx, ndy, ndz, nr, nbs[p], nbs[p + 1], r0):
            out[pi] = 0.0
            rays[pi] = 0
            continue
        samples = counts[pi]
        pat = _pattern(table, hash_key(seed, p, 0, 0), samples, sampler, _m_bits(samples), w)
        cx = np.float64(centers[p, 0])
        cy = np.float64(centers[p, 1])
        cz = np.float64(centers[p, 2])
        vals = np.empty((h, w, samples), np.float32)
        free = np.zeros((h, w), np.bool_)
        nbur = 0
        nrays = 0
        for i in range(h):
            zt, zb = row_z_bounds(i, h, param)
            for j in range(w):
                c0 = math.cos(TWO_PI * j / w)
                s0 = math.sin(TWO_PI * j / w)
                total = 0.0
                vis = 0
                for k in range(samples):
                    nx, ny, nz = _pattern_normal(pat, k, zt, zb, c0, s0)
                    dx, dy, dz = _to_world(pat[k, 3], pat[k, 4], pat[k, 5], nx, ny, nz)
                    ox = r0 * nx
                    oy = r0 * ny
                    oz = r0 * nz
                    val = 0.0
                    if sun_term > 0.0:
                        ndots = nx * sx + ny * sy + nz * sz
                        if ndots > 0.0:
                            nrays += 1
                            if sun_visible(acc, ndx, ndy, ndz, nr, nbs, p, ox, oy, oz,
                                            sx, sy, sz):
                                val = sun_term * ndots
                    nrays += 1
                    hit, th = nearest(acc, nbs, nbi, ndx, ndy, ndz, nr, complete, reach, p,
                                       ox, oy, oz, dx, dy, dz)
                    if hit == BURIED:
                        vals[i, j, k] = -1.0
                        nbur += 1
                        continue
                    if hit >= 0:
                        # Hit point relative to the hit sphere's centre (small numbers).
                        hx = cx - np.float64(centers[hit, 0]) + ox
                        hy = cy - np.float64(centers[hit, 1]) + oy
                        hz = cz - np.float64(centers[hit, 2]) + oz
                        hr = np.float64(radii[hit])
                        if hx * hx + hy * hy + hz * hz < hr * hr:
                            # The origin is inside an overlapping sphere: buried.
                            vals[i, j, k] = -1.0
                            nbur += 1
                            continue
                    # Visible: the same terms into total in the old order (same bits).
                    if val > 0.0:
                        total += val
                    if hit < 0:
                        total += sky_term
                        val += sky_term
                    else:
                        inv = 1.0 / hr
                        hx = (hx + th * dx) * inv
                        hy = (hy + th * dy) * inv
                        hz = (hz + th * dz) * inv
                        o00, o01, o10, o11, w00, w01, w10, w11 = bilinear_taps(hx, hy, hz, h,
                                                                               w, param)
                        t = t_prev[hit]
                        g = albedo * (w00 * t[o00 // w, o00 % w] + w01 * t[o01 // w, o01 % w]
                                      + w10 * t[o10 // w, o10 % w]
                                      + w11 * t[o11 // w, o11 % w])
                        total += g
                        val += g
                    vals[i, j, k] = val
                    vis += 1
                free[i, j] = vis < samples
                _finish_texel(out, pi, i, j, total, vis, samples)
        shrink(out[pi], free, samples, kappa[pi], scale)
        if nbur > 0:
            fit_buried(pat[:, ::6], vals, h, w, param, lam[pi], out[pi])
        rays[pi] = nrays
