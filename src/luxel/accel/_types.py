"""The acceleration-structure records passed to the ray-query kernels.

:class:`GridAccel` and :class:`BVHAccel` are distinct named-tuple types so that numba
compiles each kernel once per structure and dispatches at compile time (see
``_traverse.py``): a run-time branch between two traversals in one kernel cost ~75% more
time per ray in measurements (179 vs 101 ns per primary ray).

``Accel`` (both structures in one record, chosen by ``kind``) is the older layout, kept
only so the BVH kernels can be exercised through it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

KIND_GRID = 0
KIND_BVH = 1


class GridAccel(NamedTuple):
    """Spheres plus a uniform grid (fields as the ``g_*`` fields of :class:`Accel`, plus ``g_spheres``).

    ``g_spheres`` (M, 4) float32 holds (x, y, z, r) of sphere ``g_items[k]`` at row k: a copy
    that makes the spheres of a cell contiguous in memory (measured: 100 -> 63 ns per
    primary ray on a 0.5M-sphere block, for 16 bytes per reference).
    """

    centers: np.ndarray
    radii: np.ndarray
    g_lo: np.ndarray
    g_cell: np.ndarray
    g_dims: np.ndarray
    g_start: np.ndarray
    g_items: np.ndarray
    g_spheres: np.ndarray


class BVHAccel(NamedTuple):
    """Spheres plus a BVH (fields as the ``b_*`` fields of :class:`Accel`)."""

    centers: np.ndarray
    radii: np.ndarray
    b_lo: np.ndarray
    b_hi: np.ndarray
    b_left: np.ndarray
    b_count: np.ndarray
    b_items: np.ndarray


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
