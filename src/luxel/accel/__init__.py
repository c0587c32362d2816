"""Acceleration structures for ray queries against spheres with per-particle radii.

``build(frame)`` returns a :class:`GridAccel` or :class:`BVHAccel` record (flat arrays, see
``_types.py``). Kernels use :func:`closest_hit` / :func:`any_hit` (numba, one ray);
Python code can use :func:`closest_hit_many` / :func:`any_hit_many` on batches of rays.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..scene import Frame, Scene
from ._grid import build_grid
from ._traverse import any_hit, any_hit_many, closest_hit, closest_hit_many
from ._types import BVHAccel, GridAccel

AccelType = GridAccel | BVHAccel

__all__ = ["GridAccel", "BVHAccel", "AccelType", "build", "grid_crowding", "MAX_GRID_CROWDING", "closest_hit", "any_hit",
           "closest_hit_many", "any_hit_many"]


def _arrays(obj, radii):
    if isinstance(obj, Scene):
        obj = obj[0]
    if isinstance(obj, Frame):
        return obj.positions, obj.radii
    p = np.ascontiguousarray(obj, dtype=np.float32)
    r = np.ascontiguousarray(np.broadcast_to(np.asarray(radii, np.float32), (len(p),)))
    return p, r


#: ``build(kind="auto")`` switches from the grid to the BVH when a sphere's cell holds more
#: than this many references on average (clustered data: most cells empty, a few crowded).
#: Dense packings give ~8, uniform gases ~4; see docs/accel.md for the measurements.
MAX_GRID_CROWDING = 24.0


def grid_crowding(grid: GridAccel) -> float:
    """Mean number of references in the cell of a random reference: sum(c^2) / sum(c) over cells."""
    c = np.diff(grid.g_start).astype(np.float64)
    total = c.sum()
    return float((c * c).sum() / total) if total else 0.0


def build(scene: Frame | Scene | npt.ArrayLike, radii: float | npt.ArrayLike = 1.0,
          kind: str = "auto") -> GridAccel | BVHAccel:
    """Build an acceleration structure over the spheres of a frame.

    Parameters
    ----------
    scene : Frame, Scene (frame 0 is used) or (N, 3) array of centres
    radii : float or (N,) — only used when ``scene`` is an array
    kind : "auto", "grid" or "bvh"
        "auto" builds the grid and keeps it unless its cells are crowded
        (:func:`grid_crowding` > :data:`MAX_GRID_CROWDING`, i.e. clustered data), then
        builds the BVH. The grid traces 2-2.5x more rays per second than the BVH on dense
        packings and gases; the BVH is robust to any distribution.

    Returns
    -------
    GridAccel or BVHAccel
    """
    centers, r = _arrays(scene, radii)
    if kind not in ("auto", "grid", "bvh"):
        raise ValueError(f"unknown acceleration structure {kind!r} (use 'auto', 'grid' or 'bvh')")
    if kind in ("auto", "grid"):
        grid = GridAccel(centers, r, *build_grid(centers, r))
        if kind == "grid" or grid_crowding(grid) <= MAX_GRID_CROWDING:
            return grid
    from ._bvh import build_bvh

    return BVHAccel(centers, r, *build_bvh(centers, r))


from .._lazy import lazy_submodules as _lazy_submodules  # noqa: E402

__getattr__ = _lazy_submodules(globals())
