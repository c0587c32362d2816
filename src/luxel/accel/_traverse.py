"""Ray queries on an acceleration structure, dispatched on its type at compile time.

``closest_hit`` and ``any_hit`` are numba-callable on one ray, for use inside other kernels
(renderer, bake); each structure type gets its own specialised machine code (numba
``overload``), so a kernel compiled for a grid carries no BVH code and vice versa.
``closest_hit_many`` / ``any_hit_many`` are parallel batch versions for Python callers.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba.extending import overload

from ..config import FASTMATH, _CACHE, pjit
from ._grid import grid_query
from ._types import BVHAccel, GridAccel

INF = math.inf
_JIT = {"cache": _CACHE, "fastmath": set(FASTMATH), "nogil": True}


def closest_hit(acc, ox, oy, oz, dx, dy, dz, tmax, skip):
    """(index, t) of the nearest sphere hit by o + t d (d unit), t in [0, tmax), not ``skip``.

    Returns (-1, inf) when nothing is hit. Callable from numba kernels only.
    """
    raise NotImplementedError("closest_hit is called from numba kernels; use closest_hit_many")


def any_hit(acc, ox, oy, oz, dx, dy, dz, tmax, skip):
    """True if any sphere other than ``skip`` is hit by o + t d with t in [0, tmax). numba only."""
    raise NotImplementedError("any_hit is called from numba kernels; use any_hit_many")


def _kind(acc) -> str:
    cls = getattr(acc, "instance_class", None)
    if cls is GridAccel:
        return "grid"
    if cls is BVHAccel:
        return "bvh"
    raise numba.errors.TypingError(f"not an acceleration structure: {acc}")


@overload(closest_hit, jit_options=_JIT, inline="always")
def _closest_hit_impl(acc, ox, oy, oz, dx, dy, dz, tmax, skip):
    if _kind(acc) == "grid":
        def impl(acc, ox, oy, oz, dx, dy, dz, tmax, skip):
            return grid_query(acc, ox, oy, oz, dx, dy, dz, tmax, skip, False)
        return impl
    from ._bvh import bvh_closest_hit

    def impl_bvh(acc, ox, oy, oz, dx, dy, dz, tmax, skip):
        return bvh_closest_hit(acc, ox, oy, oz, dx, dy, dz, tmax, skip)
    return impl_bvh


@overload(any_hit, jit_options=_JIT, inline="always")
def _any_hit_impl(acc, ox, oy, oz, dx, dy, dz, tmax, skip):
    if _kind(acc) == "grid":
        def impl(acc, ox, oy, oz, dx, dy, dz, tmax, skip):
            i, _ = grid_query(acc, ox, oy, oz, dx, dy, dz, tmax, skip, True)
            return i >= 0
        return impl
    from ._bvh import bvh_any_hit

    def impl_bvh(acc, ox, oy, oz, dx, dy, dz, tmax, skip):
        return bvh_any_hit(acc, ox, oy, oz, dx, dy, dz, tmax, skip)
    return impl_bvh


@pjit
def _closest_many(acc, o, d, tmax, skip, out_i, out_t):
    for k in numba.prange(o.shape[0]):
        i, t = closest_hit(acc, o[k, 0], o[k, 1], o[k, 2], d[k, 0], d[k, 1], d[k, 2],
                           tmax[k], skip[k])
        out_i[k] = i
        out_t[k] = t


@pjit
def _any_many(acc, o, d, tmax, skip, out):
    for k in numba.prange(o.shape[0]):
        out[k] = any_hit(acc, o[k, 0], o[k, 1], o[k, 2], d[k, 0], d[k, 1], d[k, 2],
                         tmax[k], skip[k])


def _rays(origins, directions, tmax, skip):
    o = np.ascontiguousarray(origins, dtype=np.float64).reshape(-1, 3)
    d = np.ascontiguousarray(directions, dtype=np.float64).reshape(-1, 3)
    if o.shape != d.shape:
        raise ValueError(f"origins {o.shape} and directions {d.shape} differ")
    n = np.linalg.norm(d, axis=1)
    if not np.all(n > 0):
        raise ValueError("directions must be non-zero")
    d = d / n[:, None]
    tm = np.broadcast_to(np.asarray(tmax, np.float64), (len(o),)).copy()
    sk = np.broadcast_to(np.asarray(-1 if skip is None else skip, np.int64), (len(o),)).copy()
    return o, d, tm, sk


def closest_hit_many(acc, origins, directions, tmax=INF, skip=None):
    """Nearest hits of R rays.

    Parameters
    ----------
    acc : GridAccel or BVHAccel
    origins, directions : (R, 3) array_like (directions need not be normalised)
    tmax : float or (R,) — maximum distance along each (normalised) direction
    skip : int or (R,) int or None — a sphere index to ignore per ray (e.g. the ray's origin sphere)

    Returns
    -------
    index : (R,) int64, -1 where nothing is hit
    t : (R,) float64 distance to the hit (inf where nothing is hit)
    """
    o, d, tm, sk = _rays(origins, directions, tmax, skip)
    out_i = np.empty(len(o), np.int64)
    out_t = np.empty(len(o), np.float64)
    _closest_many(acc, o, d, tm, sk, out_i, out_t)
    return out_i, out_t


def any_hit_many(acc, origins, directions, tmax=INF, skip=None):
    """(R,) bool: does each ray hit a sphere within ``tmax``? Arguments as :func:`closest_hit_many`."""
    o, d, tm, sk = _rays(origins, directions, tmax, skip)
    out = np.empty(len(o), np.bool_)
    _any_many(acc, o, d, tm, sk, out)
    return out
