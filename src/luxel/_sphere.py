"""Sphere geometry shared by the acceleration structures, the renderer and the bake.

All functions are numba kernels on scalars; they compute in float64 even though the
scene stores float32, because rays that start on a sphere's surface and graze its
neighbours need the extra precision.
"""

from __future__ import annotations

import math

import numpy as np

from .config import njit

INF = math.inf


@njit
def ray_sphere(cx: float, cy: float, cz: float, r: float,
               ox: float, oy: float, oz: float,
               dx: float, dy: float, dz: float) -> float:
    """Smallest t >= 0 where the ray o + t d (d unit length) meets the sphere, or inf.

    From outside the sphere that is the entry point; from inside it is the exit point
    (a ray that starts inside an overlapping neighbour is blocked by it). Uses the
    numerically stable form of Hearn & Baker / Ray Tracing Gems ch. 7: the discriminant is
    computed from the perpendicular distance, and the near root as c / (-b + sqrt(disc)).
    """
    # Promote to float64 first: callers pass float32 scene data, and r * r in float32
    # loses ~1e-7 relative precision, visible on grazing rays.
    r = np.float64(r)
    ocx = ox - np.float64(cx)
    ocy = oy - np.float64(cy)
    ocz = oz - np.float64(cz)
    b = ocx * dx + ocy * dy + ocz * dz
    px = ocx - b * dx
    py = ocy - b * dy
    pz = ocz - b * dz
    disc = r * r - (px * px + py * py + pz * pz)
    if disc < 0.0:
        return INF
    sq = math.sqrt(disc)
    c = ocx * ocx + ocy * ocy + ocz * ocz - r * r
    if c > 0.0:
        # Outside: both roots have the sign of -b.
        if b >= 0.0:
            return INF
        return c / (-b + sq)
    # Inside (or on the surface): the far root.
    t1 = -b + sq
    return t1 if t1 >= 0.0 else INF


@njit
def normalize3(x: float, y: float, z: float) -> tuple[float, float, float]:
    """Unit vector along (x, y, z); (0, 0, 0) stays (0, 0, 0)."""
    n = math.sqrt(x * x + y * y + z * z)
    if n == 0.0:
        return 0.0, 0.0, 0.0
    return x / n, y / n, z / n
