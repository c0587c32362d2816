"""Phong shading (ambient + Lambert + specular) of a sphere hit, optionally with a shadow ray.

This is the paper's baseline: a constant ambient term stands in for all indirect light.
"""

from __future__ import annotations

import math

from ..accel import any_hit
from ..config import njit


@njit
def _pow(x, e):
    """x ** e for 0 < x <= 1; exponentiation by squaring when e is a whole number < 1024
    (the usual case, several times cheaper than the libm pow call)."""
    n = int(e)
    if n != e or n >= 1024:
        return x ** e
    result = 1.0
    while n > 0:
        if n & 1:
            result *= x
        x *= x
        n >>= 1
    return result


@njit
def phong(acc, i, px, py, pz, nx, ny, nz, vx, vy, vz, lx, ly, lz,
          ka, kd, ks, shininess, shadows, base_r, base_g, base_b):
    """Linear RGB of sphere ``i`` at point p with unit normal n, seen along -v, lit from l.

    ``v`` is the unit viewing ray direction (camera -> point) and ``l`` the unit direction
    towards the light. Returns (r, g, b) = base * (ka + kd * max(n.l, 0) * vis)
    + ks * max(r.(-v), 0)^shininess * vis, where vis is 0 when ``shadows`` and another
    sphere blocks the light (the shadow ray starts on the surface and skips sphere i).
    """
    ndotl = nx * lx + ny * ly + nz * lz
    diff = 0.0
    spec = 0.0
    if ndotl > 0.0:
        vis = 1.0
        if shadows:
            if any_hit(acc, px, py, pz, lx, ly, lz, math.inf, i):
                vis = 0.0
        if vis > 0.0:
            diff = ndotl
            # Mirror direction of the light about n, compared with the direction to the eye.
            rx = 2.0 * ndotl * nx - lx
            ry = 2.0 * ndotl * ny - ly
            rz = 2.0 * ndotl * nz - lz
            rv = -(rx * vx + ry * vy + rz * vz)
            if rv > 0.0:
                spec = ks * _pow(rv, shininess)
    s = ka + kd * diff
    return base_r * s + spec, base_g * s + spec, base_b * s + spec
