"""Visibility by splatting: project sphere bricks front to back into a depth buffer.

The alternative to casting a primary ray per pixel (``_rays.visibility_kernel``), with
the same output: ``hits`` (H, W) int32 and ``depth`` (H, W) float64, the distance along the
unit pixel-centre ray to the nearest sphere. It is faster on dense packings because most
spheres are hidden and are rejected a brick at a time:

1. :func:`~luxel.rendering._bricks.build_bricks` (once per frame, ``_bricks.py``): spheres sorted by the cell of a coarse grid
   (a *brick*, ~8 centres) that holds their centre, and within a brick by the octant of
   the brick that holds it, with each brick's tight bounds.
2. ``_project_bricks`` (per view, in parallel): each brick's screen rectangle (the bounds of
   its 8 projected corners; the whole screen when it reaches behind the eye) and its
   nearest distance from the eye.
3. ``_bin_bricks`` (in parallel over slabs): bricks in a front-to-back order (axis by axis
   away from the eye: every brick that can hide another comes first), binned by the
   horizontal bands they touch.
4. ``_raster_band`` (bands in parallel): for each brick of the band, in order, skip it
   when all the depth in its rectangle is already nearer than the brick (an 8x8 tile
   max-depth buffer, refreshed lazily); else its octants nearest the eye first, the same
   test per sphere, then every pixel of the sphere's exact screen bounds intersects its own
   ray with the sphere. ``raster_visibility`` runs it alone; the fused kernels
   (``_plt.splat_plt_raw`` / ``_pca``, ``_phong_kernels.splat_phong``) shade each band right
   after it, in the same thread.

Steps 1-3 are :func:`prepare`; the records of a band's bricks (scattered in memory, in the
band's front-to-back order) and their spheres are prefetched a few items ahead.

The order only decides how much is skipped, never the result: a brick or sphere is skipped
only when everything it could cover is already nearer.

Measured on the 0.5M block at 1024x1024, 2 threads (2026-12-15, Intel Xeon): near-octants
first, the vectorised tile refresh and the parallel binning together took 3-14% off the
visibility pass in three interleaved A/B runs (best of 4-10 passes over a 12-view orbit:
12.8 vs 13.5, 12.7 vs 13.1, 13.1 vs 15.2 ms; single passes vary by +-30%); bounding
each row by the exact roots of the disc (fewer corner pixels) and a branch-free pixel loop
were both slower (the early-out on hidden pixels is what pays), and were dropped.

The per-pixel test is the ray-sphere intersection along the *unnormalised* pixel direction
D = d0 + du u + dv v: with q = c - eye, b = D.q, C = |q|^2 - r^2, the near root is
s = C / (b + sqrt(b^2 - |D|^2 C)) (the stable form), and t = s |D|.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from .._intrinsics import prefetch
from ..config import njit, pjit
from ._bricks import Bricks, build_bricks, eye_inside  # noqa: F401 - re-exported

TILE = 8        # tile edge for the max-depth buffer, pixels
BAND = 64       # band height, rows; a multiple of TILE (measured at 0.5M, 1024x1024: 3-4%
                # faster than 32 for the fused PLT and Phong kernels; 16 slower, 128 no faster)
PF_FAR = 16     # prefetch distances in a band's brick list, items
PF_NEAR = 8


@njit
def _cam(raster):
    """Unit camera axes and the image-plane scales: (f, r, u, sx, sy) from the raster."""
    fx, fy, fz = raster[3], raster[4], raster[5]
    sx = math.sqrt(raster[6] ** 2 + raster[7] ** 2 + raster[8] ** 2)
    sy = math.sqrt(raster[9] ** 2 + raster[10] ** 2 + raster[11] ** 2)
    return (fx, fy, fz, raster[6] / sx, raster[7] / sx, raster[8] / sx,
            raster[9] / sy, raster[10] / sy, raster[11] / sy, sx, sy)


@pjit
def _project_bricks(b, raster, h, w, rect, near):
    """rect (C, 4) int32: x0, x1, y0, y1 inclusive pixel bounds (x0 > x1: off screen or
    empty); near (C,) f64: distance from the eye to the brick's bounds."""
    ex, ey, ez = raster[0], raster[1], raster[2]
    fx, fy, fz, rx, ry, rz, ux, uy, uz, sx, sy = _cam(raster)
    isx = 1.0 / sx
    isy = 1.0 / sy
    nb = b.start.shape[0] - 1
    for c in numba.prange(nb):
        if b.start[c + 1] == b.start[c]:
            rect[c, 0] = 1
            rect[c, 1] = 0
            continue
        dx = max(b.blo[c, 0] - ex, 0.0, ex - b.bhi[c, 0])
        dy = max(b.blo[c, 1] - ey, 0.0, ey - b.bhi[c, 1])
        dz = max(b.blo[c, 2] - ez, 0.0, ez - b.bhi[c, 2])
        near[c] = math.sqrt(dx * dx + dy * dy + dz * dz)
        umin = math.inf
        umax = -math.inf
        vmin = math.inf
        vmax = -math.inf
        behind = False
        zmax = -math.inf
        for k in range(8):
            px = (b.bhi[c, 0] if k & 1 else b.blo[c, 0]) - ex
            py = (b.bhi[c, 1] if k & 2 else b.blo[c, 1]) - ey
            pz = (b.bhi[c, 2] if k & 4 else b.blo[c, 2]) - ez
            z = px * fx + py * fy + pz * fz
            zmax = max(zmax, z)
            if z <= 1e-9 * (abs(px) + abs(py) + abs(pz)):
                behind = True
                continue
            iz = 1.0 / z  # one division per corner (the rectangle has a pixel of slack)
            u = (px * rx + py * ry + pz * rz) * iz * isx
            v = (px * ux + py * uy + pz * uz) * iz * isy
            umin = min(umin, u)
            umax = max(umax, u)
            vmin = min(vmin, v)
            vmax = max(vmax, v)
        if zmax <= 0.0:
            rect[c, 0] = 1
            rect[c, 1] = 0
            continue
        if behind:
            rect[c, 0] = 0
            rect[c, 1] = w - 1
            rect[c, 2] = 0
            rect[c, 3] = h - 1
            continue
        # Pixel centres (col + 0.5) / w * 2 - 1 within [umin, umax], one pixel of slack.
        x0 = int(math.floor((umin + 1.0) * 0.5 * w - 0.5)) - 1
        x1 = int(math.ceil((umax + 1.0) * 0.5 * w - 0.5)) + 1
        y0 = int(math.floor((1.0 - vmax) * 0.5 * h - 0.5)) - 1
        y1 = int(math.ceil((1.0 - vmin) * 0.5 * h - 0.5)) + 1
        rect[c, 0] = max(x0, 0)
        rect[c, 1] = min(x1, w - 1)
        rect[c, 2] = max(y0, 0)
        rect[c, 3] = min(y1, h - 1)


@njit
def _axis_order(e, n):
    """Brick indices along one axis, away from the eye's index e (either side when inside)."""
    out = np.empty(n, np.int64)
    if e <= 0:
        for k in range(n):
            out[k] = k
    elif e >= n - 1:
        for k in range(n):
            out[k] = n - 1 - k
    else:
        m = 0
        for k in range(e, -1, -1):
            out[m] = k
            m += 1
        for k in range(e + 1, n):
            out[m] = k
            m += 1
    return out


@njit(inline="always")
def _bin_part(b, ox, oy, oz, rect, band, p, np_, counts, items, fill, filling):
    """Walk part p's slabs of bricks in order: count them per band, or (``filling``) write
    them to their band's slots in ``items``."""
    nx, ny, nz = b.dims[0], b.dims[1], b.dims[2]
    for a in range(p * nz // np_, (p + 1) * nz // np_):
        for bb in range(ny):
            base = nx * (oy[bb] + ny * oz[a])
            for cc in range(nx):
                c = ox[cc] + base
                if rect[c, 0] > rect[c, 1] or rect[c, 2] > rect[c, 3]:
                    continue
                for q in range(rect[c, 2] // band, rect[c, 3] // band + 1):
                    if filling:
                        items[fill[p, q]] = c
                        fill[p, q] += 1
                    else:
                        counts[p, q] += 1


@pjit
def _bin_bricks(b, raster, rect, band, nbands, parts):
    """Per band, the bricks touching it, in front-to-back order: (bstart (nbands+1,), items).

    The outermost axis of the order is split into ``parts`` runs binned in parallel (count,
    then fill); a band lists part 0's bricks, then part 1's, ..., so the order is the serial
    one (binning 65k bricks serially took ~1 ms, ~8% of the visibility pass of a 0.5M frame
    on two threads).
    """
    nx, ny, nz = b.dims[0], b.dims[1], b.dims[2]
    inv = 1.0 / b.cell[0]
    ox = _axis_order(int(math.floor((raster[0] - b.lo[0]) * inv)), nx)
    oy = _axis_order(int(math.floor((raster[1] - b.lo[1]) * inv)), ny)
    oz = _axis_order(int(math.floor((raster[2] - b.lo[2]) * inv)), nz)
    np_ = min(parts, nz)
    counts = np.zeros((np_, nbands), np.int64)
    fill = np.empty((np_, nbands), np.int64)
    none = np.empty(0, np.int64)
    for p in numba.prange(np_):
        _bin_part(b, ox, oy, oz, rect, band, p, np_, counts, none, fill, False)
    bstart = np.zeros(nbands + 1, np.int64)
    run = 0
    for q in range(nbands):
        bstart[q] = run
        for p in range(np_):
            fill[p, q] = run
            run += counts[p, q]
    bstart[nbands] = run
    items = np.empty(run, np.int64)
    for p in numba.prange(np_):
        _bin_part(b, ox, oy, oz, rect, band, p, np_, counts, items, fill, True)
    return bstart, items


@njit(inline="always")
def _tile_max(depth, row0, col0, w):
    """Largest depth of the 8x8 tile whose top-left pixel is (row0, col0) (clipped to the
    image). A full tile keeps one running maximum per column, so the eight loads of a row
    are one vector operation; a reduction in one accumulator would not vectorise."""
    h = depth.shape[0]
    if row0 + TILE <= h and col0 + TILE <= w:
        m0 = max(0.0, depth[row0, col0])
        m1 = max(0.0, depth[row0, col0 + 1])
        m2 = max(0.0, depth[row0, col0 + 2])
        m3 = max(0.0, depth[row0, col0 + 3])
        m4 = max(0.0, depth[row0, col0 + 4])
        m5 = max(0.0, depth[row0, col0 + 5])
        m6 = max(0.0, depth[row0, col0 + 6])
        m7 = max(0.0, depth[row0, col0 + 7])
        for row in range(row0 + 1, row0 + TILE):
            m0 = max(m0, depth[row, col0])
            m1 = max(m1, depth[row, col0 + 1])
            m2 = max(m2, depth[row, col0 + 2])
            m3 = max(m3, depth[row, col0 + 3])
            m4 = max(m4, depth[row, col0 + 4])
            m5 = max(m5, depth[row, col0 + 5])
            m6 = max(m6, depth[row, col0 + 6])
            m7 = max(m7, depth[row, col0 + 7])
        return max(max(max(m0, m1), max(m2, m3)), max(max(m4, m5), max(m6, m7)))
    m = 0.0
    for row in range(row0, min(row0 + TILE, h)):
        for col in range(col0, min(col0 + TILE, w)):
            m = max(m, depth[row, col])
    return m


@njit(inline="always")
def _occluded(depth, tmax, dirty, r0, x0, x1, y0, y1, nearest, w):
    """True when every pixel of rows y0..y1, columns x0..x1 (band rows start at r0) already
    has a depth below ``nearest``; tiles are refreshed on demand."""
    for ty in range((y0 - r0) // TILE, (y1 - r0) // TILE + 1):
        for tx in range(x0 // TILE, x1 // TILE + 1):
            if dirty[ty, tx]:
                tmax[ty, tx] = _tile_max(depth, r0 + ty * TILE, tx * TILE, w)
                dirty[ty, tx] = False
            if tmax[ty, tx] >= nearest:
                return False
    return True


@njit(inline="always")
def _sphere_rect(qx, qy, qz, r, cam, h, w):
    """Inclusive pixel bounds (x0, x1, y0, y1) of a sphere (centre q relative to the eye);
    x0 > x1 when it is wholly behind the eye. Exact perspective bounds of the silhouette."""
    fx, fy, fz, rx, ry, rz, ux, uy, uz, sx, sy = cam
    z = qx * fx + qy * fy + qz * fz
    if z <= -r:
        return 1, 0, 0, 0
    if z <= r * 1.0001:
        return 0, w - 1, 0, h - 1
    x = qx * rx + qy * ry + qz * rz
    y = qx * ux + qy * uy + qz * uz
    rr = r * r
    den = 1.0 / (z * z - rr)
    kx = r * math.sqrt(max(x * x + z * z - rr, 0.0))
    ky = r * math.sqrt(max(y * y + z * z - rr, 0.0))
    u0 = (x * z - kx) * den / sx
    u1 = (x * z + kx) * den / sx
    v0 = (y * z - ky) * den / sy
    v1 = (y * z + ky) * den / sy
    # Pixel centres inside [u0, u1] x [v0, v1]; the bounds are exact to ~1e-12 pixel, the
    # margin of 1e-6 pixel keeps a silhouette pixel from being lost to rounding.
    x0 = int(math.ceil((u0 + 1.0) * 0.5 * w - 0.5 - 1e-6))
    x1 = int(math.floor((u1 + 1.0) * 0.5 * w - 0.5 + 1e-6))
    y0 = int(math.ceil((1.0 - v1) * 0.5 * h - 0.5 - 1e-6))
    y1 = int(math.floor((1.0 - v0) * 0.5 * h - 0.5 + 1e-6))
    return max(x0, 0), min(x1, w - 1), max(y0, 0), min(y1, h - 1)


@njit(inline="always")
def _raster_band(b, raster, rect, near, bstart, items, q, band, hits, depth, off):
    """Splat band q (rows q * band onwards) of the image: its bricks front to back.

    ``off`` (3, band, W) float32 (this band's rows), or (3, 0, 0) not to keep them: the
    visible point's offset from its sphere's centre, s D - q (what the PLT lookup needs, at
    three multiply-adds here instead of a square root, a division and a gather of the centre
    per pixel later)."""
    h, w = hits.shape
    keep = off.shape[1] > 0
    ex, ey, ez = raster[0], raster[1], raster[2]
    cam = _cam(raster)
    # Pixel-centre direction D(col, row) = a0 + col * au + row * av (unnormalised).
    au0, au1, au2 = raster[6] * (2.0 / w), raster[7] * (2.0 / w), raster[8] * (2.0 / w)
    av0, av1, av2 = raster[9] * (-2.0 / h), raster[10] * (-2.0 / h), raster[11] * (-2.0 / h)
    cu = 1.0 / w - 1.0
    cv = 1.0 - 1.0 / h
    a0 = raster[3] + raster[6] * cu + raster[9] * cv
    a1 = raster[4] + raster[7] * cu + raster[10] * cv
    a2 = raster[5] + raster[8] * cu + raster[11] * cv
    ntx = (w + TILE - 1) // TILE
    # 2-D views of the per-brick arrays for prefetch().
    near2 = near.reshape((near.shape[0], 1))
    start2 = b.start.reshape((b.start.shape[0], 1))
    sub2 = b.sub.reshape((b.sub.shape[0], 1))
    ids2 = b.ids.reshape((b.ids.shape[0], 1))
    r0 = q * band
    r1 = min(r0 + band, h)
    for row in range(r0, r1):
        for col in range(w):
            hits[row, col] = -1
            depth[row, col] = math.inf
    tmax = np.full(((band + TILE - 1) // TILE, ntx), math.inf)
    dirty = np.zeros(((band + TILE - 1) // TILE, ntx), np.bool_)
    for it in range(bstart[q], bstart[q + 1]):
        c = items[it]
        # The band's bricks are scattered in memory: start loading the record of the
        # brick PF_FAR items ahead, and the spheres of the one PF_NEAR ahead (the record
        # loaded by then), most of them never read (hidden bricks), cheap when unused.
        if it + PF_FAR < bstart[q + 1]:
            cf = items[it + PF_FAR]
            prefetch(rect, cf, 0)
            prefetch(near2, cf, 0)
            prefetch(start2, cf, 0)
        if it + PF_NEAR < bstart[q + 1]:
            cn = items[it + PF_NEAR]
            kn = b.start[cn]
            prefetch(b.spheres, kn, 0)
            prefetch(b.spheres, kn + 4, 0)
            prefetch(sub2, 8 * cn, 0)
            prefetch(ids2, kn, 0)
        y0 = max(rect[c, 2], r0)
        y1 = min(rect[c, 3], r1 - 1)
        if _occluded(depth, tmax, dirty, r0, rect[c, 0], rect[c, 1], y0, y1, near[c], w):
            continue
        # The brick's octants nearest the eye first (the same axis-by-axis order as the
        # bricks'), so that the spheres behind are rejected by the tests below rather
        # than drawn and then overdrawn.
        cx = b.lo[0] + b.cell[0] * (c % b.dims[0] + 0.5)
        cy = b.lo[1] + b.cell[1] * ((c // b.dims[0]) % b.dims[1] + 0.5)
        cz = b.lo[2] + b.cell[2] * (c // (b.dims[0] * b.dims[1]) + 0.5)
        flip = int(ex >= cx) + 2 * int(ey >= cy) + 4 * int(ez >= cz)
        for so in range(8):
            o = 8 * c + (so ^ flip)
            for k in range(b.sub[o], b.sub[o + 1]):
                qx = np.float64(b.spheres[k, 0]) - ex
                qy = np.float64(b.spheres[k, 1]) - ey
                qz = np.float64(b.spheres[k, 2]) - ez
                rad = np.float64(b.spheres[k, 3])
                sx0, sx1, sy0, sy1 = _sphere_rect(qx, qy, qz, rad, cam, h, w)
                sy0 = max(sy0, r0)
                sy1 = min(sy1, r1 - 1)
                if sx0 > sx1 or sy0 > sy1:
                    continue
                qq = qx * qx + qy * qy + qz * qz
                cc = qq - rad * rad
                tnear = math.sqrt(qq) - rad
                if _occluded(depth, tmax, dirty, r0, sx0, sx1, sy0, sy1, tnear, w):
                    continue
                sid = b.ids[k]
                for row in range(sy0, sy1 + 1):
                    d0 = a0 + av0 * row
                    d1 = a1 + av1 * row
                    d2 = a2 + av2 * row
                    hit_any = False
                    for col in range(sx0, sx1 + 1):
                        # Hidden already by something nearer than the sphere's nearest point:
                        # the common case when overdrawing, decided before any square root.
                        if depth[row, col] <= tnear:
                            continue
                        D0 = d0 + au0 * col
                        D1 = d1 + au1 * col
                        D2 = d2 + au2 * col
                        bq = D0 * qx + D1 * qy + D2 * qz
                        dd = D0 * D0 + D1 * D1 + D2 * D2
                        disc = bq * bq - dd * cc
                        if disc >= 0.0 and bq > 0.0:
                            s = cc / (bq + math.sqrt(disc))
                            t = s * math.sqrt(dd)
                            if t < depth[row, col]:
                                depth[row, col] = t
                                hits[row, col] = sid
                                hit_any = True
                                if keep:
                                    off[0, row - r0, col] = s * D0 - qx
                                    off[1, row - r0, col] = s * D1 - qy
                                    off[2, row - r0, col] = s * D2 - qz
                    if hit_any:
                        ty = (row - r0) // TILE
                        for tx in range(sx0 // TILE, sx1 // TILE + 1):
                            dirty[ty, tx] = True


@pjit
def _raster_bands(b, raster, rect, near, bstart, items, order, band, hits, depth):
    none = np.empty((3, 0, 0), np.float32)
    for oi in numba.prange(order.shape[0]):
        _raster_band(b, raster, rect, near, bstart, items, order[oi], band, hits, depth, none)


class Splat(NamedTuple):
    """What the band kernels need besides the bricks: from :func:`prepare`."""

    rect: np.ndarray    # (C, 4) int32 screen rectangle of each brick
    near: np.ndarray    # (C,) f64 distance from the eye to each brick
    bstart: np.ndarray  # (nbands + 1,) int64: band q's bricks are items[bstart[q]:bstart[q+1]]
    items: np.ndarray   # brick indices, band by band, front to back
    order: np.ndarray   # band indices in the order the threads take them
    band: int           # rows per band


def prepare(bricks: Bricks, raster: np.ndarray, h: int, w: int, threads: int) -> Splat:
    """Project and bin ``bricks`` for an h x w image (steps 2 and 3 of the module docstring)."""
    nbands = (h + BAND - 1) // BAND
    nb = len(bricks.start) - 1
    rect = np.empty((nb, 4), np.int32)
    near = np.empty(nb)
    _project_bricks(bricks, raster, h, w, rect, near)
    bstart, items = _bin_bricks(bricks, raster, rect, BAND, nbands, 2 * threads)
    # Interleave bands over threads (numba splits a prange into equal contiguous parts).
    order = np.concatenate([np.arange(t, nbands, threads) for t in range(threads)]).astype(np.int64)
    return Splat(rect, near, bstart, items, order, BAND)


def raster_visibility(bricks: Bricks, raster: np.ndarray, hits: np.ndarray, depth: np.ndarray,
                      threads: int) -> None:
    """Fill ``hits`` (H, W) int32 and ``depth`` (H, W) float64 as the ray caster would, by
    splatting ``bricks`` (see the module docstring). ``raster``: ``Camera.raster()``."""
    h, w = hits.shape
    sp = prepare(bricks, raster, h, w, threads)
    _raster_bands(bricks, raster, sp.rect, sp.near, sp.bstart, sp.items, sp.order, sp.band,
                  hits, depth)
