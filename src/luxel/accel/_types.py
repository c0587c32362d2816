"""The acceleration-structure records passed to the ray-query kernels.

:class:`GridAccel` and :class:`BVHAccel` are distinct named-tuple types so that numba
compiles each kernel once per structure and dispatches at compile time (see
``_traverse.py``): a run-time branch between two traversals in one kernel cost ~75% more
time per ray in measurements (179 vs 101 ns per primary ray).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

class GridAccel(NamedTuple):
    """Spheres plus a uniform grid.

    ==============  ============  ===============================================================
    field           dtype/shape   meaning
    ==============  ============  ===============================================================
    centers         f32 (N, 3)    sphere centres (world units)
    radii           f32 (N,)      sphere radii
    g_lo            f64 (3,)      lower corner of the grid box
    g_cell          f64 (3,)      cell edge lengths (all equal)
    g_dims          i64 (3,)      number of cells along x, y, z
    g_start         i64 (C+1,)    items of cell c are g_items[g_start[c]:g_start[c+1]],
                                  c = ix + nx * (iy + ny * iz)
    g_items         i32 (M,)      sphere indices, each sphere in every cell its box touches
    g_spheres       f32 (M, 4)    (x, y, z, r) of sphere g_items[k], row by row
    ==============  ============  ===============================================================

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
    """Spheres plus a bounding volume hierarchy.

    ==============  ============  ===============================================================
    field           dtype/shape   meaning
    ==============  ============  ===============================================================
    centers         f32 (N, 3)    sphere centres (world units)
    radii           f32 (N,)      sphere radii
    b_lo, b_hi      f32 (K, 3)    node bounding boxes; node 0 is the root
    b_left          i32 (K,)      internal node: index of first child (second is +1);
                                  leaf: offset of its first item in b_items
    b_count         i32 (K,)      0 for an internal node, number of items for a leaf
    b_items         i32 (P,)      sphere indices, leaf by leaf
    ==============  ============  ===============================================================
    """

    centers: np.ndarray
    radii: np.ndarray
    b_lo: np.ndarray
    b_hi: np.ndarray
    b_left: np.ndarray
    b_count: np.ndarray
    b_items: np.ndarray
