"""Near-neighbour lists of spheres, for secondary rays that start on a sphere's surface.

In a dense packing almost every ray leaving a sphere's surface is stopped by one of its
nearest neighbours, so the bake tests those first (closest first) and only walks the
acceleration structure when none of them is hit — or, for a nearest-hit query, when the hit
found might not be the nearest. The list of particle p holds every q != p with
|c_q - c_p| <= r_p + r_q + reach, so a hit at distance t <= reach found among the neighbours
is exactly the nearest hit: any sphere met before it must come within t of the ray origin,
which lies on p's surface.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from ..config import njit, pjit


class Neighbours(NamedTuple):
    """Per-particle neighbour lists: particle p's are ``items[start[p]:start[p+1]]``, sorted by
    surface gap |c_q - c_p| - r_q - r_p (nearest first). ``complete[p]`` is False where the list
    was cut at ``max_per`` entries (then a nearest-hit query must walk the structure).

    ``dx, dy, dz, r`` (M,) float64 hold each entry's centre *relative to its owner's centre*
    and its radius, contiguous per owner: the bake tests a ray against a whole list in one
    branch-free loop that the compiler vectorises, with small, well-conditioned numbers.
    """

    start: np.ndarray   # (N+1,) int64
    items: np.ndarray   # (M,) int32
    complete: np.ndarray  # (N,) bool
    reach: float
    dx: np.ndarray
    dy: np.ndarray
    dz: np.ndarray
    r: np.ndarray


@njit
def _cells(centers, lo, inv_h, dims):
    n = centers.shape[0]
    cell = np.empty(n, np.int64)
    for i in range(n):
        cx = min(max(int((centers[i, 0] - lo[0]) * inv_h), 0), dims[0] - 1)
        cy = min(max(int((centers[i, 1] - lo[1]) * inv_h), 0), dims[1] - 1)
        cz = min(max(int((centers[i, 2] - lo[2]) * inv_h), 0), dims[2] - 1)
        cell[i] = cx + dims[0] * (cy + dims[1] * cz)
    return cell


@pjit
def _scan(centers, radii, lo, inv_h, dims, cstart, order, reach, max_per, start, items, complete,
          fill):
    """Count (fill=False) or fill and sort (fill=True) the neighbour lists."""
    n = centers.shape[0]
    nx, ny, nz = dims[0], dims[1], dims[2]
    for p in numba.prange(n):
        px = np.float64(centers[p, 0])
        py = np.float64(centers[p, 1])
        pz = np.float64(centers[p, 2])
        rp = np.float64(radii[p])
        cx = min(max(int((px - lo[0]) * inv_h), 0), nx - 1)
        cy = min(max(int((py - lo[1]) * inv_h), 0), ny - 1)
        cz = min(max(int((pz - lo[2]) * inv_h), 0), nz - 1)
        count = 0
        full = True
        base = start[p] if fill else 0
        for z in range(max(cz - 1, 0), min(cz + 2, nz)):
            for y in range(max(cy - 1, 0), min(cy + 2, ny)):
                for x in range(max(cx - 1, 0), min(cx + 2, nx)):
                    c = x + nx * (y + ny * z)
                    for k in range(cstart[c], cstart[c + 1]):
                        q = order[k]
                        if q == p:
                            continue
                        dx = np.float64(centers[q, 0]) - px
                        dy = np.float64(centers[q, 1]) - py
                        dz = np.float64(centers[q, 2]) - pz
                        lim = rp + np.float64(radii[q]) + reach
                        if dx * dx + dy * dy + dz * dz > lim * lim:
                            continue
                        if count >= max_per:
                            full = False
                            continue
                        if fill:
                            items[base + count] = q
                        count += 1
        if not fill:
            start[p + 1] = count
            complete[p] = full
            continue
        # Insertion sort by surface gap: the nearest neighbours block the most rays.
        for a in range(1, count):
            q = items[base + a]
            gq = (np.sqrt((centers[q, 0] - px) ** 2 + (centers[q, 1] - py) ** 2
                          + (centers[q, 2] - pz) ** 2) - radii[q])
            b = a - 1
            while b >= 0:
                s = items[base + b]
                gs = (np.sqrt((centers[s, 0] - px) ** 2 + (centers[s, 1] - py) ** 2
                              + (centers[s, 2] - pz) ** 2) - radii[s])
                if gs <= gq:
                    break
                items[base + b + 1] = s
                b -= 1
            items[base + b + 1] = q


def build_neighbours(centers: np.ndarray, radii: np.ndarray, reach: float,
                     max_per: int = 48) -> Neighbours | None:
    """Neighbour lists of every sphere (see :class:`Neighbours`), or None when they would not
    help: radii so disparate that the search cells get huge (max radius > 4 x median)."""
    r64 = radii.astype(np.float64)
    rmax = float(r64.max())
    if rmax > 4.0 * float(np.median(r64)):
        return None
    lo = centers.min(axis=0).astype(np.float64)
    hi = centers.max(axis=0).astype(np.float64)
    h = 2.0 * rmax + reach
    dims = np.maximum(np.ceil((hi - lo) / h).astype(np.int64), 1)
    while np.prod(dims) > 8 * len(radii) + 64:
        h *= 1.5
        dims = np.maximum(np.ceil((hi - lo) / h).astype(np.int64), 1)
    cell = _cells(centers, lo, 1.0 / h, dims)
    order = np.argsort(cell, kind="stable").astype(np.int64)
    cstart = np.zeros(int(np.prod(dims)) + 1, np.int64)
    np.cumsum(np.bincount(cell, minlength=len(cstart) - 1), out=cstart[1:])
    n = len(radii)
    start = np.zeros(n + 1, np.int64)
    complete = np.ones(n, np.bool_)
    dummy = np.zeros(0, np.int32)
    _scan(centers, radii, lo, 1.0 / h, dims, cstart, order, float(reach), max_per, start, dummy,
          complete, False)
    np.cumsum(start[1:], out=start[1:])
    items = np.empty(int(start[-1]), np.int32)
    _scan(centers, radii, lo, 1.0 / h, dims, cstart, order, float(reach), max_per, start, items,
          complete, True)
    owner = np.repeat(np.arange(n), np.diff(start))
    rel = centers[items].astype(np.float64) - centers[owner].astype(np.float64)
    return Neighbours(start, items, complete, float(reach),
                      np.ascontiguousarray(rel[:, 0]), np.ascontiguousarray(rel[:, 1]),
                      np.ascontiguousarray(rel[:, 2]), radii[items].astype(np.float64))


def empty_neighbours(n: int) -> Neighbours:
    """Neighbour lists with no entries (every query walks the acceleration structure)."""
    z = np.zeros(0, np.float64)
    return Neighbours(np.zeros(n + 1, np.int64), np.zeros(0, np.int32), np.zeros(n, np.bool_),
                      0.0, z, z.copy(), z.copy(), z.copy())
