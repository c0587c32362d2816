"""A bounding-volume hierarchy over spheres: a fast linear (Morton-code) builder and the
closest-hit / any-hit traversal kernels.

Build (:func:`build_bvh`), in four passes over flat arrays:

1. Morton codes of the sphere centres, quantised in the *cube* around the centres' box
   (one scale for all axes, so a split on a Morton bit halves the longest extent, also for
   flat or elongated scenes). The code and the sphere index are packed into one uint64
   key (code in the high bits), so a plain ``np.sort`` (faster than ``np.argsort``) gives
   both the order and the codes; as many bits per axis (up to 21) as fit beside the index.
2. A top-down split of the sorted range at the highest Morton bit that differs in it (the
   binary search of Karras 2012 / Lauterbach 2009); ranges with identical codes (coincident
   centres) are split at the middle. Ranges of at most ``leaf_size`` become leaves.
   Nodes are numbered depth first, the two children of a node always as a pair
   (``b_left[i]``, ``b_left[i] + 1``), so that a traversal going left first walks memory
   forwards and a node's children share a cache line.
3. Leaves hold contiguous ranges of the sorted order, so ``b_items`` is the sort order itself.
4. Boxes bottom up (children always have larger indices than their parent): a leaf's box
   is the union of centre +- radius of its spheres, computed in float64 and rounded
   outwards to float32 with a small relative pad, so a float32 box never clips a sphere
   that the float64 ray-sphere test would hit (grazing rays).

Traversal: ordered (the nearer child first, nodes whose entry t is not below the best hit
so far are pruned) with a fixed 64-entry stack allocated on the machine stack (an
``alloca``, no heap allocation per ray). Zero direction components use a huge finite
inverse (1e30) instead of inf, so ``0 * inf = NaN`` never reaches the slab test: a ray lying in a
slab plane is treated as inside that slab (boxes are closed), which is what rays along
lattice planes need. A leaf's spheres are tested with :func:`luxel._sphere.ray_sphere`.

Precision note: inside numba, ``float(x)`` of a float32 value stays float32 (it does not
widen), so float32 array elements are widened with ``np.float64(...)``; passing float32
centres/radii to ``ray_sphere`` would compute ``r * r`` in float32 and lose grazing hits.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from .._sphere import ray_sphere
from ..config import njit
from ..errors import LuxelError

__all__ = ["build_bvh", "bvh_closest_hit", "bvh_any_hit", "STACK_SIZE"]

#: Traversal stack depth (the literal 96 in the kernels). Every split consumes at least one
#: bit of the 64-bit sort key, so the tree is at most 64 levels deep, and a traversal pushes
#: at most one entry per level: 96 entries cannot overflow.
STACK_SIZE = 96
# Zero direction components get this inverse instead of inf (see module docstring).
_BIG = 1e30
# Relative outward pad of the float32 leaf boxes (float32 rounding is ~6e-8 relative).
_PAD = 4e-7


# --------------------------------------------------------------------------------------
# A fixed-size scratch array on the machine stack (no NRT allocation per call).
# --------------------------------------------------------------------------------------

@intrinsic
def _stack_alloc(typingctx, size, dtype):  # type: ignore[no-untyped-def]
    """``alloca`` of ``size`` (an integer literal) elements of ``dtype``; a raw pointer."""
    if not isinstance(size, types.IntegerLiteral):
        return None
    n = int(size.literal_value)
    dt = dtype.dtype

    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        # alloca_once puts the alloca in the entry block, so inlining into a loop is safe.
        return cgutils.alloca_once(builder, context.get_value_type(dt), size=n)

    return types.CPointer(dt)(size, dtype), codegen


# --------------------------------------------------------------------------------------
# Build
# --------------------------------------------------------------------------------------

@njit
def _expand_bits(v: np.uint64) -> np.uint64:
    """Spread the low 21 bits of ``v`` so that two zero bits follow each (for 63-bit Morton)."""
    v &= np.uint64(0x1FFFFF)
    v = (v | (v << np.uint64(32))) & np.uint64(0x1F00000000FFFF)
    v = (v | (v << np.uint64(16))) & np.uint64(0x1F0000FF0000FF)
    v = (v | (v << np.uint64(8))) & np.uint64(0x100F00F00F00F00F)
    v = (v | (v << np.uint64(4))) & np.uint64(0x10C30C30C30C30C3)
    v = (v | (v << np.uint64(2))) & np.uint64(0x1249249249249249)
    return v


@njit
def _morton_keys(centers: np.ndarray, bits: int, idx_bits: int) -> np.ndarray:
    """(N,) uint64 keys: the 3*bits Morton code of each centre, shifted left by idx_bits,
    or'ed with the centre's index."""
    n = centers.shape[0]
    lo0 = lo1 = lo2 = math.inf
    hi0 = hi1 = hi2 = -math.inf
    for i in range(n):
        x = np.float64(centers[i, 0])
        y = np.float64(centers[i, 1])
        z = np.float64(centers[i, 2])
        lo0 = min(lo0, x)
        lo1 = min(lo1, y)
        lo2 = min(lo2, z)
        hi0 = max(hi0, x)
        hi1 = max(hi1, y)
        hi2 = max(hi2, z)
    ext = max(hi0 - lo0, hi1 - lo1, hi2 - lo2)
    qmax = float((1 << bits) - 1)
    scale = qmax / ext if ext > 0.0 else 0.0
    keys = np.empty(n, np.uint64)
    sh = np.uint64(idx_bits)
    for i in range(n):
        qx = min(max((np.float64(centers[i, 0]) - lo0) * scale, 0.0), qmax)
        qy = min(max((np.float64(centers[i, 1]) - lo1) * scale, 0.0), qmax)
        qz = min(max((np.float64(centers[i, 2]) - lo2) * scale, 0.0), qmax)
        code = ((_expand_bits(np.uint64(qx)) << np.uint64(2))
                | (_expand_bits(np.uint64(qy)) << np.uint64(1))
                | _expand_bits(np.uint64(qz)))
        keys[i] = (code << sh) | np.uint64(i)
    return keys


@njit
def _clz64(x: np.uint64) -> int:
    """Number of leading zero bits of a non-zero uint64."""
    n = 0
    b = np.uint64(1) << np.uint64(63)
    # A branchy loop is fine here: it runs once per internal node.
    while (x & b) == np.uint64(0):
        n += 1
        b >>= np.uint64(1)
    return n


@njit
def _split_hierarchy(keys: np.ndarray, leaf_size: int,
                     b_left: np.ndarray, b_count: np.ndarray) -> int:
    """Top-down Morton split of the sorted ``keys`` (N,) into nodes; returns the node count.

    Fills ``b_left``/``b_count`` (each of length >= 2N - 1) as documented in
    :class:`~luxel.accel._types.BVHAccel`; leaf items are positions in the sorted order.
    Only the code bits of ``keys`` matter for the split: ties in code are split at the middle,
    and since the low bits of a key are the sphere index, keys are all distinct.
    """
    n = keys.shape[0]
    st_node = np.empty(128, np.int64)
    st_a = np.empty(128, np.int64)
    st_b = np.empty(128, np.int64)
    sp = 0
    st_node[0] = 0
    st_a[0] = 0
    st_b[0] = n
    sp = 1
    nxt = 1
    while sp > 0:
        sp -= 1
        node = st_node[sp]
        a = st_a[sp]
        b = st_b[sp]
        cnt = b - a
        if cnt <= leaf_size:
            b_left[node] = a
            b_count[node] = cnt
            continue
        ka = keys[a]
        kb = keys[b - 1]
        # Highest differing bit of first and last key; keys are sorted so every key in
        # [a, b) shares the bits above it and the split is where that bit turns to 1.
        # (Keys differ at least in their index bits, so in a run of equal codes this
        # becomes a split on index bits: close to the middle, never empty.)
        diff = ka ^ kb
        bit = np.uint64(1) << np.uint64(63 - _clz64(diff))
        lo = a
        hi = b - 1  # keys[hi] has the bit, keys[a] has not
        while hi - lo > 1:
            m = (lo + hi) >> 1
            if keys[m] & bit:
                hi = m
            else:
                lo = m
        split = hi
        c = nxt
        nxt += 2
        b_left[node] = c
        b_count[node] = 0
        # Push the right child first so the left one is numbered (and walked) first.
        st_node[sp] = c + 1
        st_a[sp] = split
        st_b[sp] = b
        sp += 1
        st_node[sp] = c
        st_a[sp] = a
        st_b[sp] = split
        sp += 1
    return nxt


@njit
def _round_down32(v: float) -> np.float32:
    f = np.float32(v)
    if float(f) > v:
        f = np.nextafter(f, np.float32(-np.inf))
    return f


@njit
def _round_up32(v: float) -> np.float32:
    f = np.float32(v)
    if float(f) < v:
        f = np.nextafter(f, np.float32(np.inf))
    return f


@njit
def _fit_boxes(centers: np.ndarray, radii: np.ndarray, items: np.ndarray,
               b_left: np.ndarray, b_count: np.ndarray, nn: int,
               b_lo: np.ndarray, b_hi: np.ndarray) -> None:
    """Fill the (nn, 3) float32 node boxes bottom up (children come after their parent)."""
    for i in range(nn - 1, -1, -1):
        k = b_count[i]
        if k > 0:
            s = b_left[i]
            l0 = l1 = l2 = math.inf
            h0 = h1 = h2 = -math.inf
            for j in range(s, s + k):
                p = items[j]
                r = np.float64(radii[p])
                x = np.float64(centers[p, 0])
                y = np.float64(centers[p, 1])
                z = np.float64(centers[p, 2])
                # Pad relative to the coordinates' magnitude: the slab test's rounding
                # scales with it, not with r.
                px = r + _PAD * (abs(x) + r)
                py = r + _PAD * (abs(y) + r)
                pz = r + _PAD * (abs(z) + r)
                l0 = min(l0, x - px)
                l1 = min(l1, y - py)
                l2 = min(l2, z - pz)
                h0 = max(h0, x + px)
                h1 = max(h1, y + py)
                h2 = max(h2, z + pz)
            b_lo[i, 0] = _round_down32(l0)
            b_lo[i, 1] = _round_down32(l1)
            b_lo[i, 2] = _round_down32(l2)
            b_hi[i, 0] = _round_up32(h0)
            b_hi[i, 1] = _round_up32(h1)
            b_hi[i, 2] = _round_up32(h2)
        else:
            c = b_left[i]
            for ax in range(3):
                b_lo[i, ax] = min(b_lo[c, ax], b_lo[c + 1, ax])
                b_hi[i, ax] = max(b_hi[c, ax], b_hi[c + 1, ax])


@njit
def _build_rest(centers: np.ndarray, radii: np.ndarray, keys: np.ndarray, leaf_size: int,
                idx_bits: int):  # type: ignore[no-untyped-def]
    n = keys.shape[0]
    mask = np.uint64((1 << idx_bits) - 1)
    items = np.empty(n, np.int32)
    for i in range(n):
        items[i] = np.int32(keys[i] & mask)
    cap = 2 * n - 1
    b_left = np.empty(cap, np.int32)
    b_count = np.empty(cap, np.int32)
    nn = _split_hierarchy(keys, leaf_size, b_left, b_count)
    b_lo = np.empty((nn, 3), np.float32)
    b_hi = np.empty((nn, 3), np.float32)
    _fit_boxes(centers, radii, items, b_left, b_count, nn, b_lo, b_hi)
    return b_lo, b_hi, b_left[:nn].copy(), b_count[:nn].copy(), items


def build_bvh(centers: np.ndarray, radii: np.ndarray, leaf_size: int = 4
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Build a BVH over spheres (linear BVH on Morton codes of the centres).

    Parameters
    ----------
    centers : (N, 3) float32
        Sphere centres (world units). Converted to C-contiguous float32 if needed.
    radii : (N,) float32
        Sphere radii (world units, >= 0).
    leaf_size : int
        Largest number of spheres in a leaf (1 to 64).

    Returns
    -------
    (b_lo, b_hi, b_left, b_count, b_items)
        f32 (K, 3), f32 (K, 3), i32 (K,), i32 (K,), i32 (N,): the BVH fields of
        :class:`~luxel.accel._types.BVHAccel`; node 0 is the root, K <= 2N - 1.
    """
    centers = np.ascontiguousarray(centers, dtype=np.float32)
    radii = np.ascontiguousarray(radii, dtype=np.float32)
    n = centers.shape[0]
    if centers.ndim != 2 or centers.shape[1] != 3 or radii.shape != (n,) or n < 1:
        raise LuxelError(f"build_bvh: need centers (N, 3) and radii (N,) with N >= 1, got "
                         f"{centers.shape} and {radii.shape}")
    if n >= 2**31:
        raise LuxelError(f"build_bvh: at most 2^31 - 1 spheres, got {n}")
    leaf_size = int(leaf_size)
    if not 1 <= leaf_size <= 64:
        raise LuxelError(f"build_bvh: leaf_size must be in 1..64, got {leaf_size}")
    idx_bits = max(1, int(n - 1).bit_length())
    bits = min(21, (64 - idx_bits) // 3)
    keys = _morton_keys(centers, bits, idx_bits)
    # np.sort on uint64 is faster than numba's sort and than np.argsort (the index rides
    # in the low bits of the key).
    keys.sort()
    return _build_rest(centers, radii, keys, leaf_size, idx_bits)


# --------------------------------------------------------------------------------------
# Traversal
# --------------------------------------------------------------------------------------

@njit
def _inv(d: float) -> float:
    """1/d, or +-_BIG for a zero component (sign of the zero), so no 0 * inf = NaN arises."""
    if d != 0.0:
        return 1.0 / d
    return -_BIG if math.copysign(1.0, d) < 0.0 else _BIG


@njit
def bvh_closest_hit(acc, ox: float, oy: float, oz: float, dx: float, dy: float, dz: float,
                    tmax: float, skip: int) -> tuple[int, float]:  # type: ignore[no-untyped-def]
    """Nearest sphere hit by the ray o + t d with 0 <= t < tmax, ignoring sphere ``skip``.

    ``acc`` is an :class:`~luxel.accel._types.BVHAccel`; ``d`` must be
    unit length; ``skip`` is a sphere index or -1. Returns (sphere index or -1, t or inf),
    t in world units along d. Spheres containing the origin are hit at their exit point
    (see :func:`luxel._sphere.ray_sphere`). Allocates nothing (the stack is an alloca).
    """
    b_lo = acc.b_lo
    b_hi = acc.b_hi
    b_left = acc.b_left
    b_count = acc.b_count
    items = acc.b_items
    cen = acc.centers
    rad = acc.radii
    ix = _inv(dx)
    iy = _inv(dy)
    iz = _inv(dz)
    st_n = numba.carray(_stack_alloc(96, np.int32), 96)
    st_t = numba.carray(_stack_alloc(96, np.float64), 96)
    best = tmax
    hit = -1
    # The root box once, so that the loop below only ever tests child pairs.
    t0 = (np.float64(b_lo[0, 0]) - ox) * ix
    t1 = (np.float64(b_hi[0, 0]) - ox) * ix
    tn = min(t0, t1)
    tf = max(t0, t1)
    t0 = (np.float64(b_lo[0, 1]) - oy) * iy
    t1 = (np.float64(b_hi[0, 1]) - oy) * iy
    tn = max(tn, min(t0, t1))
    tf = min(tf, max(t0, t1))
    t0 = (np.float64(b_lo[0, 2]) - oz) * iz
    t1 = (np.float64(b_hi[0, 2]) - oz) * iz
    tn = max(tn, min(t0, t1), 0.0)
    tf = min(tf, max(t0, t1), best)
    if tn > tf:
        return -1, math.inf
    sp = 0
    node = 0
    while True:
        cnt = b_count[node]
        if cnt == 0:
            c = b_left[node]
            # Slab test of both children (written out: a helper returning tuples, flat
            # uint64-indexed views and sign-selected near/far planes all measured slower).
            t0 = (np.float64(b_lo[c, 0]) - ox) * ix
            t1 = (np.float64(b_hi[c, 0]) - ox) * ix
            an = min(t0, t1)
            af = max(t0, t1)
            t0 = (np.float64(b_lo[c, 1]) - oy) * iy
            t1 = (np.float64(b_hi[c, 1]) - oy) * iy
            an = max(an, min(t0, t1))
            af = min(af, max(t0, t1))
            t0 = (np.float64(b_lo[c, 2]) - oz) * iz
            t1 = (np.float64(b_hi[c, 2]) - oz) * iz
            an = max(an, min(t0, t1), 0.0)
            af = min(af, max(t0, t1), best)
            c1 = c + 1
            t0 = (np.float64(b_lo[c1, 0]) - ox) * ix
            t1 = (np.float64(b_hi[c1, 0]) - ox) * ix
            bn = min(t0, t1)
            bf = max(t0, t1)
            t0 = (np.float64(b_lo[c1, 1]) - oy) * iy
            t1 = (np.float64(b_hi[c1, 1]) - oy) * iy
            bn = max(bn, min(t0, t1))
            bf = min(bf, max(t0, t1))
            t0 = (np.float64(b_lo[c1, 2]) - oz) * iz
            t1 = (np.float64(b_hi[c1, 2]) - oz) * iz
            bn = max(bn, min(t0, t1), 0.0)
            bf = min(bf, max(t0, t1), best)
            ha = an <= af
            hb = bn <= bf
            if ha and hb:
                # Both hit: go to the nearer, push the farther with its entry t.
                if bn < an:
                    st_n[sp] = c
                    st_t[sp] = an
                    node = c1
                else:
                    st_n[sp] = c1
                    st_t[sp] = bn
                    node = c
                sp += 1
                continue
            if ha:
                node = c
                continue
            if hb:
                node = c1
                continue
        else:
            s = b_left[node]
            for j in range(s, s + cnt):
                p = items[j]
                if p == skip:
                    continue
                t = ray_sphere(np.float64(cen[p, 0]), np.float64(cen[p, 1]),
                               np.float64(cen[p, 2]), np.float64(rad[p]),
                               ox, oy, oz, dx, dy, dz)
                if t < best:
                    best = t
                    hit = p
        # Pop the next node whose entry is not beyond the best hit so far.
        while True:
            if sp == 0:
                if hit < 0:
                    return -1, math.inf
                return hit, best
            sp -= 1
            if st_t[sp] <= best:
                node = st_n[sp]
                break


@njit
def bvh_any_hit(acc, ox: float, oy: float, oz: float, dx: float, dy: float, dz: float,
                tmax: float, skip: int) -> bool:  # type: ignore[no-untyped-def]
    """Whether the ray o + t d (d unit length) hits any sphere other than ``skip`` with
    0 <= t < tmax. ``acc``: an :class:`~luxel.accel._types.BVHAccel`.
    Returns at the first hit found; allocates nothing."""
    b_lo = acc.b_lo
    b_hi = acc.b_hi
    b_left = acc.b_left
    b_count = acc.b_count
    items = acc.b_items
    cen = acc.centers
    rad = acc.radii
    ix = _inv(dx)
    iy = _inv(dy)
    iz = _inv(dz)
    st_n = numba.carray(_stack_alloc(96, np.int32), 96)
    t0 = (np.float64(b_lo[0, 0]) - ox) * ix
    t1 = (np.float64(b_hi[0, 0]) - ox) * ix
    tn = min(t0, t1)
    tf = max(t0, t1)
    t0 = (np.float64(b_lo[0, 1]) - oy) * iy
    t1 = (np.float64(b_hi[0, 1]) - oy) * iy
    tn = max(tn, min(t0, t1))
    tf = min(tf, max(t0, t1))
    t0 = (np.float64(b_lo[0, 2]) - oz) * iz
    t1 = (np.float64(b_hi[0, 2]) - oz) * iz
    tn = max(tn, min(t0, t1), 0.0)
    tf = min(tf, max(t0, t1), tmax)
    if tn > tf:
        return False
    sp = 0
    node = 0
    while True:
        cnt = b_count[node]
        if cnt == 0:
            c = b_left[node]
            # Slab test of both children (written out: a helper returning tuples, flat
            # uint64-indexed views and sign-selected near/far planes all measured slower).
            t0 = (np.float64(b_lo[c, 0]) - ox) * ix
            t1 = (np.float64(b_hi[c, 0]) - ox) * ix
            an = min(t0, t1)
            af = max(t0, t1)
            t0 = (np.float64(b_lo[c, 1]) - oy) * iy
            t1 = (np.float64(b_hi[c, 1]) - oy) * iy
            an = max(an, min(t0, t1))
            af = min(af, max(t0, t1))
            t0 = (np.float64(b_lo[c, 2]) - oz) * iz
            t1 = (np.float64(b_hi[c, 2]) - oz) * iz
            an = max(an, min(t0, t1), 0.0)
            af = min(af, max(t0, t1), tmax)
            c1 = c + 1
            t0 = (np.float64(b_lo[c1, 0]) - ox) * ix
            t1 = (np.float64(b_hi[c1, 0]) - ox) * ix
            bn = min(t0, t1)
            bf = max(t0, t1)
            t0 = (np.float64(b_lo[c1, 1]) - oy) * iy
            t1 = (np.float64(b_hi[c1, 1]) - oy) * iy
            bn = max(bn, min(t0, t1))
            bf = min(bf, max(t0, t1))
            t0 = (np.float64(b_lo[c1, 2]) - oz) * iz
            t1 = (np.float64(b_hi[c1, 2]) - oz) * iz
            bn = max(bn, min(t0, t1), 0.0)
            bf = min(bf, max(t0, t1), tmax)
            ha = an <= af
            hb = bn <= bf
            if ha and hb:
                # Nearer first pays off for shadow rays too: blockers near the origin
                # (the neighbours of the shaded sphere) are the likely ones.
                if bn < an:
                    st_n[sp] = c
                    node = c1
                else:
                    st_n[sp] = c1
                    node = c
                sp += 1
                continue
            if ha:
                node = c
                continue
            if hb:
                node = c1
                continue
        else:
            s = b_left[node]
            for j in range(s, s + cnt):
                p = items[j]
                if p == skip:
                    continue
                t = ray_sphere(np.float64(cen[p, 0]), np.float64(cen[p, 1]),
                               np.float64(cen[p, 2]), np.float64(rad[p]),
                               ox, oy, oz, dx, dy, dz)
                if t < tmax:
                    return True
        if sp == 0:
            return False
        sp -= 1
        node = st_n[sp]
