"""Uniform grid over spheres: counting-sort build and 3D-DDA traversal (Amanatides & Woo 1987).

Each sphere is listed in every cell its bounding box touches, so a ray walking the cells in
order can stop as soon as its best hit lies inside the current cell. For the dense
packings that are luxel's main use (DEM, MD, granular media: about one sphere per cell),
a primary ray is usually done after one or two cells.
"""

from __future__ import annotations

import math

import numpy as np

from .._sphere import INF, ray_sphere
from ..config import njit


def choose_cell(centers: np.ndarray, radii: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                per_cell: float = 1.0, max_cells: int = 1 << 26) -> float:
    """Cell edge length (world units) for a grid over these spheres.

    About ``per_cell`` sphere centres per cell on average, but never smaller than the mean
    diameter (smaller cells would list each sphere in many cells), and few enough cells
    that the cell table stays below ``max_cells`` entries.
    """
    n = len(radii)
    ext = np.maximum(hi - lo, 1e-6 * max(float(np.max(hi - lo)), 1e-30))
    vol = float(np.prod(ext))
    h = (vol * per_cell / n) ** (1.0 / 3.0)
    h = max(h, 2.0 * float(np.mean(radii)))
    while np.prod(np.ceil(ext / h)) > max_cells:
        h *= 1.25
    return h


@njit
def _scatter(centers, radii, lo, inv_cell, dims, counts, start, items, fill):
    """Visit every cell each sphere's box touches: count references (``fill`` False, into
    ``counts``) or write them (``fill`` True, into ``items`` at offsets ``start``)."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    cursor = start[:-1].copy()
    for i in range(centers.shape[0]):
        r = radii[i]
        x0 = min(max(int((centers[i, 0] - r - lo[0]) * inv_cell), 0), nx - 1)
        x1 = min(max(int((centers[i, 0] + r - lo[0]) * inv_cell), 0), nx - 1)
        y0 = min(max(int((centers[i, 1] - r - lo[1]) * inv_cell), 0), ny - 1)
        y1 = min(max(int((centers[i, 1] + r - lo[1]) * inv_cell), 0), ny - 1)
        z0 = min(max(int((centers[i, 2] - r - lo[2]) * inv_cell), 0), nz - 1)
        z1 = min(max(int((centers[i, 2] + r - lo[2]) * inv_cell), 0), nz - 1)
        for z in range(z0, z1 + 1):
            for y in range(y0, y1 + 1):
                base = nx * (y + ny * z)
                for x in range(x0, x1 + 1):
                    c = base + x
                    if fill:
                        items[cursor[c]] = i
                        cursor[c] += 1
                    else:
                        counts[c] += 1


@njit
def _gather(centers, radii, items, out):
    for k in range(items.shape[0]):
        j = items[k]
        out[k, 0] = centers[j, 0]
        out[k, 1] = centers[j, 1]
        out[k, 2] = centers[j, 2]
        out[k, 3] = radii[j]


def build_grid(centers: np.ndarray, radii: np.ndarray, per_cell: float = 1.0
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Build the grid fields of :class:`~luxel.accel._types.Accel`.

    Parameters
    ----------
    centers : (N, 3) float32
    radii : (N,) float32
    per_cell : float
        Target mean number of sphere centres per cell.

    Returns
    -------
    g_lo (3,) f64, g_cell (3,) f64, g_dims (3,) i64, g_start (C+1,) i64, g_items (M,) i32,
    g_spheres (M, 4) f32
    """
    lo, hi = grid_bounds(centers, radii)
    return grid_fields(centers, radii, lo, hi, choose_cell(centers, radii, lo, hi, per_cell))


def grid_bounds(centers: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi), each (3,) float64: the spheres' bounding box, padded so that hit points
    computed in float64 from float32 data always fall inside."""
    c64 = centers.astype(np.float64)
    r64 = radii.astype(np.float64)
    lo = (c64 - r64[:, None]).min(axis=0)
    hi = (c64 + r64[:, None]).max(axis=0)
    pad = 1e-5 * max(float(np.max(hi - lo)), float(r64.max())) + 1e-6
    return lo - pad, hi + pad


def grid_fields(centers: np.ndarray, radii: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                h: float) -> tuple:
    """The grid fields (as :func:`build_grid` returns them) of cubic cells of edge ``h`` over
    the box [lo, hi] (from :func:`grid_bounds`)."""
    dims = np.maximum(np.ceil((hi - lo) / h).astype(np.int64), 1)
    counts = np.zeros(int(np.prod(dims)), np.int64)
    _scatter(centers, radii, lo, 1.0 / h, dims, counts, np.zeros(1, np.int64),
             np.zeros(0, np.int32), False)
    start = np.zeros(len(counts) + 1, np.int64)
    np.cumsum(counts, out=start[1:])
    items = np.empty(int(start[-1]), np.int32)
    _scatter(centers, radii, lo, 1.0 / h, dims, counts, start, items, True)
    spheres = np.empty((len(items), 4), np.float32)
    _gather(centers, radii, items, spheres)
    return lo, np.full(3, h), dims, start, items, spheres


@njit
def _axis_setup(o, d, lo, h, n, t0):
    """Per-axis DDA state at parameter t0: (cell, step, t of next boundary, t per cell)."""
    c = int(math.floor((o + t0 * d - lo) / h))
    c = min(max(c, 0), n - 1)
    if d > 0.0:
        inv = 1.0 / d
        return c, 1, (lo + (c + 1) * h - o) * inv, h * inv
    if d < 0.0:
        inv = 1.0 / d
        return c, -1, (lo + c * h - o) * inv, -h * inv
    return c, 0, INF, INF


@njit
def _slab(lo, hi, o, d, t0, t1):
    """Narrow [t0, t1] to the slab lo <= o + t d <= hi; empty interval means a miss."""
    if d == 0.0:
        if o < lo or o > hi:
            return 1.0, 0.0
        return t0, t1
    inv = 1.0 / d
    ta = (lo - o) * inv
    tb = (hi - o) * inv
    if ta > tb:
        ta, tb = tb, ta
    return max(t0, ta), min(t1, tb)


@njit(inline="always")
def grid_query(acc, ox, oy, oz, dx, dy, dz, tmax, skip, any_hit):
    """Walk the grid along the ray; return (index, t) of the nearest hit in [0, tmax).

    ``d`` must be unit length. Sphere ``skip`` is ignored (-1: none). With ``any_hit`` the
    walk stops at the first hit found (not necessarily the nearest). Returns (-1, inf)
    when nothing is hit. Scalars only: no allocation per ray.
    """
    lox, loy, loz = acc.g_lo[0], acc.g_lo[1], acc.g_lo[2]
    h = acc.g_cell[0]
    nx, ny, nz = acc.g_dims[0], acc.g_dims[1], acc.g_dims[2]
    t0, t1 = _slab(lox, lox + nx * h, ox, dx, 0.0, tmax)
    t0, t1 = _slab(loy, loy + ny * h, oy, dy, t0, t1)
    t0, t1 = _slab(loz, loz + nz * h, oz, dz, t0, t1)
    if t0 > t1:
        return -1, INF
    cx, sx, tnx, tdx = _axis_setup(ox, dx, lox, h, nx, t0)
    cy, sy, tny, tdy = _axis_setup(oy, dy, loy, h, ny, t0)
    cz, sz, tnz, tdz = _axis_setup(oz, dz, loz, h, nz, t0)
    best = tmax
    besti = -1
    start = acc.g_start
    items = acc.g_items
    sph = acc.g_spheres
    while True:
        ci = cx + nx * (cy + ny * cz)
        for k in range(start[ci], start[ci + 1]):
            sx_ = np.float64(sph[k, 0])
            sy_ = np.float64(sph[k, 1])
            sz_ = np.float64(sph[k, 2])
            r = np.float64(sph[k, 3])
            # Cheap rejections before the exact (stable) test, which only the few survivors
            # pay for: the sphere lies wholly beyond the best hit, or the ray's line clearly
            # misses it (b^2 - c < 0 with a margin for the cancellation in b^2 - c).
            qx = sx_ - ox
            qy = sy_ - oy
            qz = sz_ - oz
            b = qx * dx + qy * dy + qz * dz
            if b - r >= best:
                continue
            bb = b * b
            if bb - (qx * qx + qy * qy + qz * qz - r * r) < -1e-9 * (bb + 1.0):
                continue
            t = ray_sphere(sx_, sy_, sz_, r, ox, oy, oz, dx, dy, dz)
            if t < best:
                j = items[k]
                if j == skip:
                    continue
                best = t
                besti = j
                if any_hit:
                    return besti, best
        # Leave the cell through the nearest boundary.
        if tnx <= tny and tnx <= tnz:
            texit = tnx
            if (besti >= 0 and best <= texit) or texit > t1:
                break
            cx += sx
            if cx < 0 or cx >= nx:
                break
            tnx += tdx
        elif tny <= tnz:
            texit = tny
            if (besti >= 0 and best <= texit) or texit > t1:
                break
            cy += sy
            if cy < 0 or cy >= ny:
                break
            tny += tdy
        else:
            texit = tnz
            if (besti >= 0 and best <= texit) or texit > t1:
                break
            cz += sz
            if cz < 0 or cz >= nz:
                break
            tnz += tdz
    if besti < 0:
        return -1, INF
    return besti, best
