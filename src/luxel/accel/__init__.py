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

__all__ = ["GridAccel", "BVHAccel", "AccelType", "build", "closest_hit", "any_hit",
           "closest_hit_many", "any_hit_many"]


def _arrays(obj, radii):
    if isinstance(obj, Scene):
        obj = obj[0]
    if isinstance(obj, Frame):
        return obj.positions, obj.radii
    p = np.ascontiguousarray(obj, dtype=np.float32)
    r = np.ascontiguousarray(np.broadcast_to(np.asarray(radii, np.float32), (len(p),)))
    return p, r


def build(scene: Frame | Scene | npt.ArrayLike, radii: float | npt.ArrayLike = 1.0,
          kind: str = "auto") -> GridAccel | BVHAccel:
    """Build an acceleration structure over the spheres of a frame.

    Parameters
    ----------
    scene : Frame, Scene (frame 0 is used) or (N, 3) array of centres
    radii : float or (N,) — only used when ``scene`` is an array
    kind : "auto", "grid" or "bvh"
        "auto" picks the grid when the spheres fill their box evenly (dense packings,
        gases) and the BVH when they are clustered (see docs/accel.md for measurements).

    Returns
    -------
    GridAccel or BVHAccel
    """
    centers, r = _arrays(scene, radii)
    if kind == "auto":
        kind = "grid"
    if kind == "grid":
        return GridAccel(centers, r, *build_grid(centers, r))
    if kind == "bvh":
        from ._bvh import build_bvh

        return BVHAccel(centers, r, *build_bvh(centers, r))
    raise ValueError(f"unknown acceleration structure {kind!r} (use 'auto', 'grid' or 'bvh')")
