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
#: A point whose squared distance from a centre is within ON_SURFACE * r^2 of r^2 lies on
#: the sphere (float64 rounding of points computed on a coincident sphere is ~1e-16 r^2).
ON_SURFACE = 1e-9


@njit
def ray_sphere(cx: float, cy: float, cz: float, r: float,
               ox: float, oy: float, oz: float,
               dx: float, dy: float, dz: float) -> float:
    """Smallest t >= 0 where the ray o + t d (d unit length) meets the sphere, or inf.

    From outside the sphere that is the entry point; from inside it is the exit point
    (a ray that starts inside an overlapping neighbour is blocked by it). A ray starting on
    the surface (within ``ON_SURFACE`` r^2) counts as outside: it misses when it leaves. Uses the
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
    if c > -ON_SURFACE * (r * r):
        # Outside, or on the surface to rounding: both roots have the sign of -b, so a ray
        # leaving the surface misses. (A ray from a point of a coincident sphere, which
        # lies on this one's surface, must not be blocked by it at random by rounding.)
        if b >= 0.0:
            return INF
        return max(c, 0.0) / (-b + sq)
    # Inside: the far root.
    t1 = -b + sq
    return t1 if t1 >= 0.0 else INF


# --- Texture parametrizations -----------------------------------------------------------
# A particle's texture has H rows and W columns in world axes (spheres are isotropic, no
# per-particle frame). Columns are azimuth phi from +x towards +y: column j spans
# phi in [2 pi j / W, 2 pi (j + 1) / W). Rows are bands of the polar angle from +z, row 0
# at the north pole; the parametrization decides where the row boundaries lie:
#
#   LATLONG (DESIGN.md):      row i spans theta in [pi i / H, pi (i + 1) / H)
#   EQUAL_AREA (Lambert's cylindrical equal-area map): row i spans z = cos(theta) in
#                             [1 - 2 (i + 1) / H, 1 - 2 i / H), so every texel has the same area
#
# Both are "rows by z, columns by phi", which keeps one sampler and one lookup for both.

LATLONG = 0
EQUAL_AREA = 1
PARAMETRIZATIONS = {"latlong": LATLONG, "equal-area": EQUAL_AREA}


@njit
def row_z_bounds(i, h, param):
    """(z_top, z_bottom) = cos(theta) at the top and bottom edges of row i of h rows."""
    if param == EQUAL_AREA:
        return 1.0 - 2.0 * i / h, 1.0 - 2.0 * (i + 1) / h
    return math.cos(math.pi * i / h), math.cos(math.pi * (i + 1) / h)


@njit
def texel_normal(i, j, h, w, param, u0, u1):
    """Unit normal of the point of texel (i, j) at (u0, u1) in [0, 1)^2, uniform in area."""
    zt, zb = row_z_bounds(i, h, param)
    z = zt + (zb - zt) * u0
    s = math.sqrt(max(0.0, 1.0 - z * z))
    phi = 2.0 * math.pi * (j + u1) / w
    return s * math.cos(phi), s * math.sin(phi), z


@njit
def normal_to_texcoord(nx, ny, nz, h, w, param):
    """Continuous texture coordinates (row, column) of unit normal n: texel (i, j) covers
    [i, i + 1) x [j, j + 1), so its centre is (i + 0.5, j + 0.5)."""
    z = min(1.0, max(-1.0, nz))
    if param == EQUAL_AREA:
        row = (1.0 - z) * 0.5 * h
    else:
        row = math.acos(z) / math.pi * h
    phi = math.atan2(ny, nx)
    if phi < 0.0:
        phi += 2.0 * math.pi
    return row, phi / (2.0 * math.pi) * w


# Odd polynomial a * P(a^2) of degree 15 for atan(a), a in [0, 1] (iteratively reweighted
# least squares towards minimax): max error 3.7e-8 rad, i.e. < 1e-6 texel at 16 texels per pi.
_ATAN = (0.9999993356, -0.3332986083, 0.1994656587, -0.1390862988, 0.0964219693,
         -0.0559123099, 0.0218629406, -0.0040545613)
HALF_PI = 0.5 * math.pi
TWO_PI = 2.0 * math.pi


@njit(inline="always")
def atan2_fast(y, x):
    """atan2(y, x) in [-pi, pi] by a polynomial on [0, 1] and octant reduction.

    Written without branches (selects) and with Estrin's scheme for the polynomial: the
    Horner chain and the octant branches measured 11 ns per call, this ~4 ns.
    """
    ax = abs(x)
    ay = abs(y)
    a = min(ax, ay) / max(max(ax, ay), 1e-300)
    s = a * a
    s2 = s * s
    s4 = s2 * s2
    p = ((_ATAN[0] + _ATAN[1] * s) + s2 * (_ATAN[2] + _ATAN[3] * s)
         + s4 * ((_ATAN[4] + _ATAN[5] * s) + s2 * (_ATAN[6] + _ATAN[7] * s)))
    r = p * a
    r = HALF_PI - r if ay > ax else r
    r = math.pi - r if x < 0.0 else r
    return -r if y < 0.0 else r


@njit
def texcoord(nx, ny, nz, h, w, param):
    """(row, col) continuous texture coordinates of normal n (texel (i, j) covers
    [i, i+1) x [j, j+1)); equal to ``_sphere.normal_to_texcoord`` up to the arctangent's error.
    n must be a unit vector for the equal-area map; any length will do for lat-long."""
    if param == EQUAL_AREA:
        row = (1.0 - min(1.0, max(-1.0, nz))) * 0.5 * h
    else:
        row = atan2_fast(math.sqrt(nx * nx + ny * ny), nz) * (h / math.pi)
    phi = atan2_fast(ny, nx)
    if phi < 0.0:
        phi += TWO_PI
    return row, phi * (w / TWO_PI)


@njit
def bilinear_taps(nx, ny, nz, h, w, param):
    """Flat texel offsets (row * w + col) and weights of the four bilinear taps of normal n.

    Returns (o00, o01, o10, o11, w00, w01, w10, w11): rows i0 <= i1 clamped to [0, h-1],
    columns j0, j1 = j0 + 1 wrapped mod w.
    """
    row, col = texcoord(nx, ny, nz, h, w, param)
    return _taps(row, col, h, w)


@njit
def _taps(row, col, th, tw):
    """Flat offsets and weights of the four bilinear taps at texture coordinates (row, col)."""
    y = row - 0.5
    x = col - 0.5
    fy0 = math.floor(y)
    fx0 = math.floor(x)
    fy = y - fy0
    fx = x - fx0
    i0 = min(max(int(fy0), 0), th - 1)
    i1 = min(max(int(fy0) + 1, 0), th - 1)
    j0 = int(fx0)
    if j0 < 0:
        j0 += tw
    elif j0 >= tw:
        j0 -= tw
    j1 = j0 + 1
    if j1 == tw:
        j1 = 0
    return (i0 * tw + j0, i0 * tw + j1, i1 * tw + j0, i1 * tw + j1,
            (1.0 - fy) * (1.0 - fx), (1.0 - fy) * fx, fy * (1.0 - fx), fy * fx)


@njit
def onb(nx, ny, nz):
    """Two unit tangents t, b (returned flat: tx, ty, tz, bx, by, bz) completing n to an orthonormal basis
    (Duff et al. 2017, "Building an orthonormal basis, revisited": branchless, no NaN)."""
    sign = 1.0 if nz >= 0.0 else -1.0
    a = -1.0 / (sign + nz)
    b = nx * ny * a
    return 1.0 + sign * nx * nx * a, sign * b, -sign * nx, b, sign + ny * ny * a, -ny


@njit
def cosine_direction(nx, ny, nz, u0, u1):
    """Direction in the hemisphere about n with density cos(angle to n) / pi."""
    r = math.sqrt(u0)
    phi = 2.0 * math.pi * u1
    lx = r * math.cos(phi)
    ly = r * math.sin(phi)
    lz = math.sqrt(max(0.0, 1.0 - u0))
    tx, ty, tz, bx, by, bz = onb(nx, ny, nz)
    return (lx * tx + ly * bx + lz * nx,
            lx * ty + ly * by + lz * ny,
            lx * tz + ly * bz + lz * nz)
