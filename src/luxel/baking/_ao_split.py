"""Ambient occlusion split into near and far occlusion (the recipe's ``ao_estimator="split"``).

A ray from a point x of a particle's surface is stopped either by a sphere of the particle's
neighbour list (a *near* occluder: the direction lies in that sphere's cap as seen from x)
or, failing that, by some farther sphere. So T(x) = f(x) r(x) with

    f(x) = P(w misses every near cap)                  (cosine-weighted w)
    r(x) = P(w escapes the scene | w misses the near caps),

and the two factors are estimated apart, from the same samples as ``ao_chunk``'s:

* **near, f**: per sample, where the sample's near caps are pairwise disjoint (always for one
  neighbour, the pair; usually for the few neighbours of a gas), 1 - sum of the caps'
  cosine-weighted solid angles, each the exact form factor of a sphere seen from a tilted
  differential area (Howell's catalogue; clipped by the horizon); else the indicator that the
  sample's direction misses every cap (the plain estimate). Both have mean f(x_k) given the
  sample's point, so the texel's mean of them is an unbiased estimate of the texel's mean of f,
  and in the exact case it carries no direction noise at all: near a contact, where one
  neighbour's cap is most of the occlusion (issue 13's band), only the texel-area noise of the
  points is left.
* **far, r**: the fraction of the samples that miss the near caps whose ray then escapes,
  pooled over the texel and its 8 neighbours (1-2-1 weights, phi wrapped, theta clamped, as
  ``_denoise``): far occluders are seen alike from neighbouring texels (they are farther than
  one mean radius from the surface), so r varies slowly while f holds the sharp structure of
  contacts. Where the neighbourhood traced no far ray, the particle's pooled fraction (or 1).

T_texel = mean(f-estimates) x r_pooled. A ratio estimator: biased by O(1/n) and by the
variation of r over 3x3 texels (measured on the quality suite with f and r together:
docs/baking.md). Buried samples (inside a neighbour) are left out as in ``ao_chunk`` and the
texels holding them refitted by ``_buried`` with each visible sample's value f_k x r. A pure
function of the particle's samples: deterministic, thread- and chunk-independent.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .._rng import hash_key
from .._sphere import row_z_bounds
from ..accel import any_hit
from ..config import njit, pjit
from ._buried import fit_buried, whole_buried
from ._denoise import shrink
from ._kernels import TWO_PI, _m_bits, _pattern, _pattern_normal, _to_world
from ._neighbour_rays import INSIDE, nb_query

#: Near caps are integrated exactly only for neighbour lists of at most this many spheres
#: (the pairwise disjointness test costs k^2; dense lists overlap anyway).
EXACT_MAX = 4


@njit(inline="always")
def sphere_form_factor(h, cphi):
    """Cosine-weighted solid angle / pi of a sphere seen from a point outside it: ``h`` =
    distance to its centre / its radius (> 1), ``cphi`` = cosine of the angle between the
    point's normal and the direction to the centre. Exact, with the horizon (Howell's
    catalogue, "differential planar element to sphere", tilted): cphi / h^2 when the sphere
    lies wholly above the tangent plane, 0 wholly below."""
    ih = 1.0 / h
    if cphi >= ih:
        return cphi * ih * ih
    if cphi <= -ih:
        return 0.0
    x = math.sqrt(max(h * h - 1.0, 0.0))
    sphi = math.sqrt(max(1.0 - cphi * cphi, 1e-300))
    a = min(max(x / (h * sphi), -1.0), 1.0)
    b = min(max(-x * cphi / sphi, -1.0), 1.0)
    return max(0.0, 0.5 - math.asin(a) / math.pi
               + (cphi * math.acos(b) - x * math.sqrt(max(0.0, 1.0 - h * h * cphi * cphi)))
               / (math.pi * h * h))


@njit(inline="always")
def near_free(ndx, ndy, ndz, nr, s, e, ox, oy, oz, nx, ny, nz):
    """1 - the near caps' total cosine-weighted solid angle / pi seen from o (normal n,
    relative to the owner's centre) when the caps above the horizon are pairwise disjoint,
    else -1 (then the caller uses the sample's indicator). The point must lie outside every
    neighbour (not buried)."""
    tot = 0.0
    for k in range(s, e):
        ax = ndx[k] - ox
        ay = ndy[k] - oy
        az = ndz[k] - oz
        d = math.sqrt(ax * ax + ay * ay + az * az)
        hk = d / nr[k]
        ck = (ax * nx + ay * ny + az * nz) / d
        if ck <= -1.0 / hk:
            continue  # wholly below the horizon: neither occludes nor overlaps a cap above
        sk = 1.0 / hk  # sin of the cap's angular radius
        for m in range(s, k):
            bx = ndx[m] - ox
            by = ndy[m] - oy
            bz = ndz[m] - oz
            dm = math.sqrt(bx * bx + by * by + bz * bz)
            hm = dm / nr[m]
            if (bx * nx + by * ny + bz * nz) / dm <= -1.0 / hm:
                continue
            sm = 1.0 / hm
            cos_ab = (ax * bx + ay * by + az * bz) / (d * dm)
            # Disjoint iff the angle between the centres >= the sum of the angular radii.
            if cos_ab > math.sqrt(1.0 - sk * sk) * math.sqrt(1.0 - sm * sm) - sk * sm:
                return -1.0
        tot += sphere_form_factor(hk, ck)
    return 1.0 - tot


@pjit
def ao_split_chunk(acc, nb, start, stop, smp, max_distance, out, counts, lam, kappa, exact):
    """Ambient occlusion textures of particles [start, stop) into ``out`` (stop-start, h, w)
    float32 by the split estimator (module docstring); the arguments and the buried samples
    as :func:`~luxel.baking._kernels.ao_chunk`. ``exact`` (stop-start,) bool: the particles
    whose near caps are integrated exactly where they are disjoint (at most
    :data:`EXACT_MAX` neighbours; only with ``max_distance`` = inf: a cap cut at a distance
    is not a sphere's). Returns the number of rays (samples not buried), as ``ao_chunk``."""
    nbs, ndx, ndy, ndz, nr = nb.start, nb.dx, nb.dy, nb.dz, nb.r
    h, w, param, _samples, seed, sampler, table = smp
    centers = acc.centers
    radii = acc.radii
    m = stop - start
    exact_ok = max_distance == math.inf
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
        exact_p = exact_ok and exact[pi] and e_ - s_ <= EXACT_MAX
        samples = counts[pi]
        pat = _pattern(table, hash_key(seed, p, 0, 0), samples, sampler, _m_bits(samples), w)
        vals = np.empty((h, w, samples), np.float32)
        fsum = np.zeros((h, w))
        nout = np.zeros((h, w))
        nesc = np.zeros((h, w))
        vis = np.zeros((h, w), np.int64)
        free = np.zeros((h, w), np.bool_)
        nbur = 0
        for i in range(h):
            zt, zb = row_z_bounds(i, h, param)
            for j in range(w):
                c0 = math.cos(TWO_PI * j / w)
                s0 = math.sin(TWO_PI * j / w)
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
                    vis[i, j] += 1
                    g = -1.0
                    if exact_p:
                        g = near_free(ndx, ndy, ndz, nr, s_, e_, ox, oy, oz, nx, ny, nz)
                    if g < 0.0:
                        g = 1.0 if q == 0 else 0.0
                    fsum[i, j] += g
                    vals[i, j, k] = g
                    if q == 0:
                        nout[i, j] += 1.0
                        if not any_hit(acc, cx + ox, cy + oy, cz + oz, dx, dy, dz,
                                       max_distance, p):
                            nesc[i, j] += 1.0
                nrays += vis[i, j]
                free[i, j] = vis[i, j] < samples
        # The far factor, pooled over each texel's 3x3 neighbourhood.
        tout = nout.sum()
        rall = nesc.sum() / tout if tout > 0.0 else 1.0
        for i in range(h):
            for j in range(w):
                if vis[i, j] == 0:
                    out[pi, i, j] = 0.0
                    continue
                a = 0.0
                b = 0.0
                for di in range(-1, 2):
                    ii = min(max(i + di, 0), h - 1)
                    wi = 2.0 if di == 0 else 1.0
                    for dj in range(-1, 2):
                        jj = j + dj
                        if jj < 0:
                            jj += w
                        elif jj >= w:
                            jj -= w
                        wt = wi * (2.0 if dj == 0 else 1.0)
                        a += wt * nesc[ii, jj]
                        b += wt * nout[ii, jj]
                rf = a / b if b > 0.0 else rall
                out[pi, i, j] = fsum[i, j] / vis[i, j] * rf
                for k in range(samples):
                    if vals[i, j, k] >= 0.0:
                        vals[i, j, k] = vals[i, j, k] * rf
        # The shrinkage's noise model (binomial, of T) overstates the noise where the near
        # caps are exact: only the far factor's is left, none where every far ray escapes
        # (issue 13's pair: suite RMSE 0.27 -> 0.10 of the bar unshrunk). Scale kappa by the
        # particle's blocked fraction of far rays.
        kap = kappa[pi] * (1.0 - rall) if exact_p else kappa[pi]
        shrink(out[pi], free, samples, kap, 1.0)
        if nbur > 0:
            fit_buried(pat[:, ::6], vals, h, w, param, lam[pi], out[pi])
    return nrays
