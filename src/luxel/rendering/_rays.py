"""Primary rays of the camera raster, shared by the visibility and shading kernels."""

from __future__ import annotations

import math

from ..config import njit


@njit(inline="always")
def primary_dir(raster, u, v):
    """Unit direction of the camera ray through normalised image coordinates (u, v) in [-1, 1]
    (``raster``: ``Camera.raster()``)."""
    dx = raster[3] + raster[6] * u + raster[9] * v
    dy = raster[4] + raster[7] * u + raster[10] * v
    dz = raster[5] + raster[8] * u + raster[11] * v
    inv = 1.0 / math.sqrt(dx * dx + dy * dy + dz * dz)
    return dx * inv, dy * inv, dz * inv


@njit(inline="always")
def visible_point(raster, row, col, h, w, t):
    """The point at distance ``t`` (the depth buffer's value) along the primary ray of pixel
    (row, col) of an h x w raster, and the ray's unit direction: (px, py, pz, dx, dy, dz)."""
    dx, dy, dz = primary_dir(raster, 2.0 * (col + 0.5) / w - 1.0, 1.0 - 2.0 * (row + 0.5) / h)
    return raster[0] + t * dx, raster[1] + t * dy, raster[2] + t * dz, dx, dy, dz
