"""The acceleration-structure record passed to every ray-query kernel.

One named tuple type for both structures so that every kernel (renderer, bake) is
compiled once and dispatches on ``kind`` at run time; the arrays of the structure not in
use are empty.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

KIND_GRID = 0
KIND_BVH = 1


class Accel(NamedTuple):
    """Spheres plus a uniform grid (``kind == 0``) or a BVH (``kind == 1``) over them.

    ==============  ============  ===============================================================
    field           dtype/shape   meaning
    ==============  ============  ===============================================================
    kind            int           KIND_GRID or KIND_BVH
    centers         f32 (N, 3)    sphere centres (world units)
    radii           f32 (N,)      sphere radii
    g_lo            f64 (3,)      grid: lower corner of the grid box
    g_cell          f64 (3,)      grid: cell edge lengths (all equal)
    g_dims          i64 (3,)      grid: number of cells along x, y, z
    g_start         i64 (C+1,)    grid: items of cell c are g_items[g_start[c]:g_start[c+1]],
                                  c = ix + nx * (iy + ny * iz)
    g_items         i32 (M,)      grid: sphere indices, each sphere in every cell its box touches
    b_lo, b_hi      f32 (K, 3)    bvh: node bounding boxes
    b_left          i32 (K,)      bvh: internal node: index of first child (second is +1);
                                  leaf: offset of its first item in b_items
    b_count         i32 (K,)      bvh: 0 for an internal node, number of items for a leaf
    b_items         i32 (P,)      bvh: sphere indices, leaf by leaf
    ==============  ============  ===============================================================
    """

    kind: int
    centers: np.ndarray
    radii: np.ndarray
    g_lo: np.ndarray
    g_cell: np.ndarray
    g_dims: np.ndarray
    g_start: np.ndarray
    g_items: np.ndarray
    b_lo: np.ndarray
    b_hi: np.ndarray
    b_left: np.ndarray
    b_count: np.ndarray
    b_items: np.ndarray


def empty_grid_fields() -> tuple[np.ndarray, ...]:
    """Placeholder grid arrays for a BVH-only Accel."""
    return (np.zeros(3), np.ones(3), np.ones(3, np.int64), np.zeros(2, np.int64), np.zeros(0, np.int32))


def empty_bvh_fields() -> tuple[np.ndarray, ...]:
    """Placeholder BVH arrays for a grid-only Accel."""
    z3 = np.zeros((0, 3), np.float32)
    zi = np.zeros(0, np.int32)
    return (z3, z3.copy(), zi, zi.copy(), zi.copy())
