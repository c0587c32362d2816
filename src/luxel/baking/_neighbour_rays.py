"""Secondary-ray queries of the bake that test the origin particle's neighbour list first.

A ray leaving a sphere's surface is tested against the particle's nearest neighbours in one
branch-free loop over contiguous arrays (accel/_neighbours.py), and walks the acceleration
structure only when no neighbour settles the query. Origins are relative to the centre of
the sphere they lie on (small, well-conditioned numbers).
"""

from __future__ import annotations

import math

import numpy as np

from .._sphere import ON_SURFACE, ray_sphere
from ..accel import any_hit, closest_hit
from ..config import njit

#: ``nearest``'s answer for a ray starting inside another sphere (the point gets no light).
BURIED = -2
#: ``nb_query``'s answer for a ray starting inside a neighbour.
INSIDE = 2


@njit
def nb_blocked(ndx, ndy, ndz, nr, s, e, ox, oy, oz, dx, dy, dz, tmax):
    """Does the ray (origin o relative to the owner's centre, unit d) meet one of the
    neighbours s..e at 0 <= t < tmax? Branch-free over the list so that it vectorises
    (stopping early after blocks of 8 measured no faster)."""
    cnt = 0
    for k in range(s, e):
        ax = ndx[k] - ox
        ay = ndy[k] - oy
        az = ndz[k] - oz
        b = ax * dx + ay * dy + az * dz
        c = ax * ax + ay * ay + az * az - nr[k] * nr[k]
        disc = b * b - c
        t0 = b - math.sqrt(max(disc, 0.0))
        # Inside (beyond the surface tolerance of ray_sphere), or ahead within tmax.
        cnt += (disc >= 0.0) & ((c <= -ON_SURFACE * nr[k] * nr[k]) | ((b > 0.0) & (t0 < tmax)))
    return cnt > 0


@njit
def nb_query(ndx, ndy, ndz, nr, s, e, ox, oy, oz, dx, dy, dz, tmax):
    """:func:`nb_blocked` that tells a buried origin apart: 0 when no neighbour s..e meets the
    ray at 0 <= t < tmax, 1 when one does, ``INSIDE`` (2) when the origin lies inside one
    of them (beyond the surface tolerance). One branch-free loop, like ``nb_blocked``.

    With tmax = inf (ambient occlusion's default) the root is not needed: a sphere ahead
    (b > 0) whose line the ray meets (disc >= 0) is hit at a finite t0 < inf, so the loop
    skips the square root and gives the same answer (measured: docs/benchmarks.md)."""
    if tmax == math.inf:
        return _nb_query_open(ndx, ndy, ndz, nr, s, e, ox, oy, oz, dx, dy, dz)
    cnt = 0
    ins = 0
    for k in range(s, e):
        ax = ndx[k] - ox
        ay = ndy[k] - oy
        az = ndz[k] - oz
        b = ax * dx + ay * dy + az * dz
        c = ax * ax + ay * ay + az * az - nr[k] * nr[k]
        disc = b * b - c
        t0 = b - math.sqrt(max(disc, 0.0))
        inside = c <= -ON_SURFACE * nr[k] * nr[k]
        ins += inside
        cnt += (disc >= 0.0) & (b > 0.0) & (t0 < tmax)
    if ins > 0:
        return INSIDE
    return 1 if cnt > 0 else 0


@njit(inline="always")
def _nb_query_open(ndx, ndy, ndz, nr, s, e, ox, oy, oz, dx, dy, dz):
    """:func:`nb_query` for tmax = inf: the same answers without the square root."""
    cnt = 0
    ins = 0
    for k in range(s, e):
        ax = ndx[k] - ox
        ay = ndy[k] - oy
        az = ndz[k] - oz
        b = ax * dx + ay * dy + az * dz
        c = ax * ax + ay * ay + az * az - nr[k] * nr[k]
        ins += c <= -ON_SURFACE * nr[k] * nr[k]
        cnt += (b * b - c >= 0.0) & (b > 0.0)
    if ins > 0:
        return INSIDE
    return 1 if cnt > 0 else 0


@njit
def nb_nearest(ndx, ndy, ndz, nr, s, e, ox, oy, oz, dx, dy, dz):
    """(list position, t, buried) of the nearest neighbour hit (origin relative to the owner),
    or (-1, inf, buried); ``buried``: the origin lies inside one of the neighbours.

    One pass with the cheap form of the root, then the stable form for the winner only.
    """
    best = math.inf
    bk = -1
    buried = False
    for k in range(s, e):
        ax = ndx[k] - ox
        ay = ndy[k] - oy
        az = ndz[k] - oz
        b = ax * dx + ay * dy + az * dz
        c = ax * ax + ay * ay + az * az - nr[k] * nr[k]
        disc = b * b - c
        inside = c <= -ON_SURFACE * nr[k] * nr[k]
        buried |= inside
        if disc < 0.0 or (not inside and b <= 0.0):
            continue
        sq = math.sqrt(disc)
        t = b + sq if inside else max(b - sq, 0.0)
        if t < best:
            best = t
            bk = k
    if bk < 0:
        return -1, math.inf, buried
    return bk, ray_sphere(ndx[bk], ndy[bk], ndz[bk], nr[bk], ox, oy, oz, dx, dy, dz), buried


@njit
def nearest(acc, nbs, nbi, ndx, ndy, ndz, nr, complete, reach, cur, ox, oy, oz, dx, dy, dz):
    """Nearest sphere other than ``cur`` hit from o (relative to cur's centre): (index, t),
    (-1, inf) when the ray escapes, and (BURIED, 0) when o lies inside a sphere of cur's
    neighbour list (every sphere overlapping cur is in it: the lists keep the nearest
    first). A caller must still check whether o is inside the sphere hit (a list cut short)."""
    cx = np.float64(acc.centers[cur, 0])
    cy = np.float64(acc.centers[cur, 1])
    cz = np.float64(acc.centers[cur, 2])
    k, t, buried = nb_nearest(ndx, ndy, ndz, nr, nbs[cur], nbs[cur + 1], ox, oy, oz, dx, dy,
                              dz)
    if buried:
        return BURIED, 0.0
    q = -1
    if k >= 0:
        q = nbi[k]
        # Exact without the structure when the whole segment [o, o + t d] stays within
        # r_cur + reach of cur's centre: a sphere meeting it there is within r_cur + r_q +
        # reach of that centre, i.e. in the list (a weaker condition than t <= reach for
        # rays leaving at a slant).
        ex = ox + t * dx
        ey = oy + t * dy
        ez = oz + t * dz
        lim = np.float64(acc.radii[cur]) + reach
        if complete[cur] and ex * ex + ey * ey + ez * ez <= lim * lim:
            return q, t
    i, t2 = closest_hit(acc, cx + ox, cy + oy, cz + oz, dx, dy, dz, t, cur)
    if i < 0:
        return q, t
    return i, t2


@njit(inline="always")
def sun_visible(acc, ndx, ndy, ndz, nr, nbs, cur, ox, oy, oz, sx, sy, sz):
    """Is the sun (unit direction s) unblocked from o (relative to cur's centre)?"""
    if nb_blocked(ndx, ndy, ndz, nr, nbs[cur], nbs[cur + 1], ox, oy, oz, sx, sy, sz, math.inf):
        return False
    return not any_hit(acc, np.float64(acc.centers[cur, 0]) + ox,
                       np.float64(acc.centers[cur, 1]) + oy,
                       np.float64(acc.centers[cur, 2]) + oz, sx, sy, sz, math.inf, cur)
