"""The structure that ambient occlusion's escaping rays walk.

An AO ray that no neighbour of its origin stops walks the frame's acceleration structure
(``accel.build``: a uniform grid, or a BVH where the grid's cells would be crowded, i.e.
clustered data). Measured on the quality suite's clustered scene (docs/benchmarks.md, issue
17): a BVH walk of such a ray cost 1.6x a walk of a uniform grid with cells 1.5 mean
diameters wide, whose cells there are not crowded (the BVH is chosen by ``accel.build`` for
*its* grid: about one sphere centre per cell, far coarser on a sparse, clustered frame).
Any-hit answers do not depend on the structure walked (every sphere a ray meets lies in a
cell the ray crosses and is tested by the same ``ray_sphere``): the bits of a bake are the
same, only faster (tested).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..accel import MAX_GRID_CROWDING, BVHAccel, GridAccel, grid_crowding
from ..accel._grid import grid_bounds, grid_fields
from ..accel._neighbours import Neighbours

__all__ = ["AOLists", "WALK_CELL", "ao_lists", "ao_walk"]

#: Cell edge of AO's walking grid over a frame whose own structure is a BVH, in mean diameters.
WALK_CELL = 1.5


class AOLists(NamedTuple):
    """AO's neighbour lists (the fields of :class:`~luxel.accel._neighbours.Neighbours`,
    same meaning) and ``walk``, the structure its escaping rays walk (:func:`ao_walk`)."""

    start: np.ndarray
    items: np.ndarray
    complete: np.ndarray
    reach: float
    dx: np.ndarray
    dy: np.ndarray
    dz: np.ndarray
    r: np.ndarray
    walk: GridAccel | BVHAccel

    @property
    def lists(self) -> Neighbours:
        """The neighbour lists alone."""
        return Neighbours(*self[:8])


def _grid_with_cell(centers: np.ndarray, radii: np.ndarray, h: float,
                    max_cells: int) -> GridAccel:
    """A :class:`GridAccel` over the spheres with cells of edge ``h`` (grown by 1.25x until
    there are at most ``max_cells``); the same fields as ``accel.build``'s grid."""
    lo, hi = grid_bounds(centers, radii)
    while np.prod(np.maximum(np.ceil((hi - lo) / h), 1)) > max_cells:
        h *= 1.25
    return GridAccel(centers, radii, *grid_fields(centers, radii, lo, hi, h))


def ao_walk(acc: GridAccel | BVHAccel) -> GridAccel | BVHAccel:
    """The structure AO's escaping rays walk: ``acc`` itself if it is a grid; for a BVH, a
    uniform grid with cells of :data:`WALK_CELL` mean diameters (at most 8 cells per sphere,
    coarser if need be) unless its cells are crowded (``accel.grid_crowding`` above
    ``MAX_GRID_CROWDING``: strongly clustered data, where the BVH stays). A pure function of
    the spheres."""
    if isinstance(acc, GridAccel) or len(acc.radii) == 0:
        return acc
    n = len(acc.radii)
    h = WALK_CELL * 2.0 * float(np.mean(acc.radii, dtype=np.float64))
    grid = _grid_with_cell(acc.centers, acc.radii, h, 8 * n + 4096)
    return grid if grid_crowding(grid) <= MAX_GRID_CROWDING else acc


def ao_lists(acc: GridAccel | BVHAccel, nb: Neighbours) -> AOLists:
    """AO's lists: ``nb`` and :func:`ao_walk` of ``acc``."""
    return AOLists(*nb, ao_walk(acc))
