"""Sphere bricks: the per-frame grouping of spheres that splatting visibility reads.

Step 1 of ``_raster.py``: :func:`build_bricks` sorts the spheres by the cell of a coarse grid
(a *brick*, ~8 centres) that holds their centre, and within a brick by the octant of the
brick that holds it, with each brick's tight bounds. :func:`eye_inside` answers whether a
point lies inside any sphere by searching only the bricks near it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..config import njit

PER_BRICK = 8.0  # target sphere centres per brick


class Bricks(NamedTuple):
    """Spheres grouped by brick.

    ==========  ============  ==============================================================
    field       dtype/shape   meaning
    ==========  ============  ==============================================================
    lo          f64 (3,)      lower corner of the brick grid
    cell        f64 (3,)      brick edge length (all equal)
    dims        i64 (3,)      bricks along x, y, z
    start       i64 (C+1,)    spheres of brick c are rows start[c]:start[c+1] below
    sub         i64 (8C+1,)   within brick c, the spheres of octant o (bit 0: x, 1: y, 2: z
                              above the brick's centre) are rows sub[8c+o]:sub[8c+o+1]
    spheres     f32 (N, 4)    (x, y, z, r), brick by brick (the scene's own float32 values:
                              half the bytes of float64 for the same numbers)
    ids         i32 (N,)      sphere index of each row
    blo, bhi    f64 (C, 3)    tight bounds of each brick's spheres (radii included)
    rmax        f64 (1,)      the largest radius (0 without spheres)
    ==========  ============  ==============================================================
    """

    lo: np.ndarray
    cell: np.ndarray
    dims: np.ndarray
    start: np.ndarray
    sub: np.ndarray
    spheres: np.ndarray
    ids: np.ndarray
    blo: np.ndarray
    bhi: np.ndarray
    rmax: np.ndarray


@njit
def _brick_of(centers, lo, inv, dims, out):
    """out[i] = 8 * brick + octant of sphere i's centre within its brick."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    for i in range(centers.shape[0]):
        fx = (centers[i, 0] - lo[0]) * inv
        fy = (centers[i, 1] - lo[1]) * inv
        fz = (centers[i, 2] - lo[2]) * inv
        ix = min(max(int(fx), 0), nx - 1)
        iy = min(max(int(fy), 0), ny - 1)
        iz = min(max(int(fz), 0), nz - 1)
        o = (int(fx - ix >= 0.5) + 2 * int(fy - iy >= 0.5) + 4 * int(fz - iz >= 0.5))
        out[i] = 8 * (ix + nx * (iy + ny * iz)) + o


@njit
def _fill(centers, radii, order, start, spheres, ids, blo, bhi):
    for c in range(start.shape[0] - 1):
        for a in range(3):
            blo[c, a] = math.inf
            bhi[c, a] = -math.inf
        for k in range(start[c], start[c + 1]):
            i = order[k]
            r = np.float64(radii[i])
            ids[k] = i
            for a in range(3):
                x = np.float64(centers[i, a])
                spheres[k, a] = centers[i, a]
                blo[c, a] = min(blo[c, a], x - r)
                bhi[c, a] = max(bhi[c, a], x + r)
            spheres[k, 3] = radii[i]


def build_bricks(centers: np.ndarray, radii: np.ndarray, per_brick: float = PER_BRICK) -> Bricks:
    """Group spheres (centres (N, 3), radii (N,)) into bricks of about ``per_brick`` centres."""
    c = np.ascontiguousarray(centers, np.float32)
    r = np.ascontiguousarray(radii, np.float32)
    n = len(c)
    if n == 0:
        z3 = np.zeros(3)
        return Bricks(z3, np.ones(3), np.ones(3, np.int64), np.zeros(2, np.int64),
                      np.zeros(9, np.int64), np.zeros((0, 4), np.float32), np.zeros(0, np.int32),
                      np.zeros((1, 3)), np.zeros((1, 3)), np.zeros(1))
    lo = c.min(axis=0).astype(np.float64)
    hi = c.max(axis=0).astype(np.float64)
    ext = np.maximum(hi - lo, 1e-9 * max(1.0, float(np.abs(hi).max())))
    h = float((np.prod(ext) * per_brick / n) ** (1.0 / 3.0))
    # At least one mean diameter, and no more bricks than spheres (flat or sparse scenes).
    h = max(h, 2.0 * float(r.mean()), float(ext.max()) / 4096)
    while np.prod(np.ceil(ext / h)) > max(n, 1):
        h *= 1.25
    dims = np.maximum(np.ceil(ext / h).astype(np.int64), 1)
    key = np.empty(n, np.int64)
    _brick_of(c, lo, 1.0 / h, dims, key)
    order = np.argsort(key, kind="stable").astype(np.int64)
    nb = int(np.prod(dims))
    sub = np.zeros(8 * nb + 1, np.int64)
    np.cumsum(np.bincount(key, minlength=8 * nb), out=sub[1:])
    start = np.ascontiguousarray(sub[::8])
    spheres = np.empty((n, 4), np.float32)
    ids = np.empty(n, np.int32)
    blo = np.empty((nb, 3))
    bhi = np.empty((nb, 3))
    _fill(c, r, order, start, spheres, ids, blo, bhi)
    return Bricks(lo, np.full(3, h), dims, start, sub, spheres, ids, blo, bhi,
                  np.array([float(r.max())]))


@njit
def _cell_range(e, r, lo, h, n):
    """Cells (first, last) along one axis that can hold a centre within r of e (first > last
    when none can)."""
    a = min(max(math.floor((e - r - lo) / h), -1.0), float(n))
    z = min(max(math.floor((e + r - lo) / h), -1.0), float(n))
    return max(int(a), 0), min(int(z), n - 1)


@njit
def eye_inside(b, x, y, z):
    """Index of a sphere containing the point (x, y, z), or -1.

    A sphere that contains the point has its centre within the largest radius of it, so only
    the bricks of the grid cells within that distance are searched (a few microseconds; a
    scan of every brick's bounds took ~0.3 ms per frame at 0.5M spheres)."""
    h = b.cell[0]
    # A hair wider than the largest radius: _brick_of's rounding at a cell boundary.
    rmax = b.rmax[0] + 1e-9 * h
    x0, x1 = _cell_range(x, rmax, b.lo[0], h, b.dims[0])
    y0, y1 = _cell_range(y, rmax, b.lo[1], h, b.dims[1])
    z0, z1 = _cell_range(z, rmax, b.lo[2], h, b.dims[2])
    for iz in range(z0, z1 + 1):
        for iy in range(y0, y1 + 1):
            for ix in range(x0, x1 + 1):
                c = ix + b.dims[0] * (iy + b.dims[1] * iz)
                for k in range(b.start[c], b.start[c + 1]):
                    dx = np.float64(b.spheres[k, 0]) - x
                    dy = np.float64(b.spheres[k, 1]) - y
                    dz = np.float64(b.spheres[k, 2]) - z
                    r = np.float64(b.spheres[k, 3])
                    if dx * dx + dy * dy + dz * dz < r * r:
                        return b.ids[k]
    return -1
