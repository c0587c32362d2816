"""BVH over spheres: structure invariants and traversal against a brute-force NumPy oracle."""

from __future__ import annotations

import numpy as np
import pytest

from luxel.accel._bvh import build_bvh, bvh_any_hit, bvh_closest_hit
from luxel.accel._types import BVHAccel
from luxel.config import njit
from luxel.scene.examples import cracked_block, cube4, gas

TOL_REL = 1e-6


# ----------------------------------------------------------------------------- oracle

def brute(centers: np.ndarray, radii: np.ndarray, o: np.ndarray, d: np.ndarray,
          tmax: np.ndarray | float = np.inf, skip: np.ndarray | int = -1
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closest hit of R rays against all N spheres by the plain quadratic formula, float64.

    o, d: (R, 3); returns (index (R,) or -1, t (R,) or inf, t of every sphere (R, N)).
    Semantics of the spec: from outside a sphere the entry root, from inside (or on) it the
    exit root; hits count for 0 <= t < tmax, sphere ``skip`` never counts.
    """
    c = centers.astype(np.float64)[None, :, :]
    r = radii.astype(np.float64)[None, :]
    o = np.asarray(o, np.float64)
    d = np.asarray(d, np.float64)
    R = o.shape[0]
    tmax = np.broadcast_to(np.asarray(tmax, np.float64), (R,))
    skip = np.broadcast_to(np.asarray(skip, np.int64), (R,))
    oc = o[:, None, :] - c
    b = np.einsum("rnk,rk->rn", oc, d)          # half the linear coefficient (a = 1)
    cc = np.einsum("rnk,rnk->rn", oc, oc) - r * r
    disc = b * b - cc
    ok = disc >= 0.0
    sq = np.sqrt(np.where(ok, disc, 0.0))
    t_near = -b - sq
    t_far = -b + sq
    t = np.where(cc > 0.0, t_near, t_far)
    t = np.where(ok & (t >= 0.0), t, np.inf)
    t[np.arange(R), np.clip(skip, 0, None)] = np.where(
        skip >= 0, np.inf, t[np.arange(R), np.clip(skip, 0, None)])
    t = np.where(t < tmax[:, None], t, np.inf)
    idx = np.argmin(t, axis=1)
    tt = t[np.arange(R), idx]
    idx = np.where(np.isfinite(tt), idx, -1)
    return idx, tt, t


# ------------------------------------------------------------------------- batch calls

@njit
def _closest_batch(acc, o, d, tmax, skip):  # type: ignore[no-untyped-def]
    n = o.shape[0]
    idx = np.empty(n, np.int64)
    tt = np.empty(n, np.float64)
    for i in range(n):
        h, t = bvh_closest_hit(acc, o[i, 0], o[i, 1], o[i, 2], d[i, 0], d[i, 1], d[i, 2],
                               tmax[i], skip[i])
        idx[i] = h
        tt[i] = t
    return idx, tt


@njit
def _any_batch(acc, o, d, tmax, skip):  # type: ignore[no-untyped-def]
    n = o.shape[0]
    out = np.empty(n, np.bool_)
    for i in range(n):
        out[i] = bvh_any_hit(acc, o[i, 0], o[i, 1], o[i, 2], d[i, 0], d[i, 1], d[i, 2],
                             tmax[i], skip[i])
    return out


def make_acc(centers: np.ndarray, radii: np.ndarray, leaf_size: int = 4) -> BVHAccel:
    centers = np.ascontiguousarray(centers, np.float32)
    radii = np.ascontiguousarray(radii, np.float32)
    return BVHAccel(centers, radii,
                 *build_bvh(centers, radii, leaf_size))


def query(acc: BVHAccel, o, d, tmax=np.inf, skip=-1):  # type: ignore[no-untyped-def]
    o = np.ascontiguousarray(o, np.float64)
    d = np.ascontiguousarray(d, np.float64)
    R = o.shape[0]
    tm = np.ascontiguousarray(np.broadcast_to(np.asarray(tmax, np.float64), (R,)))
    sk = np.ascontiguousarray(np.broadcast_to(np.asarray(skip, np.int64), (R,)))
    idx, t = _closest_batch(acc, o, d, tm, sk)
    anyh = _any_batch(acc, o, d, tm, sk)
    return idx, t, anyh


def check(acc: BVHAccel, o, d, tmax=np.inf, skip=-1) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    """Compare closest_hit and any_hit with the oracle on all rays; returns (idx, t)."""
    idx, t, anyh = query(acc, o, d, tmax, skip)
    bidx, bt, tall = brute(acc.centers, acc.radii, o, d, tmax, skip)
    assert np.array_equal(idx >= 0, bidx >= 0), (
        f"hit/miss differs on {np.count_nonzero((idx >= 0) != (bidx >= 0))} rays, first at "
        f"{np.flatnonzero((idx >= 0) != (bidx >= 0))[:5]}")
    hit = bidx >= 0
    tol = TOL_REL * np.maximum(1.0, np.abs(bt[hit]))
    assert np.all(np.abs(t[hit] - bt[hit]) <= tol)
    assert np.all(np.isinf(t[~hit]))
    # Index exactly as the oracle, except for exact ties (then the oracle's t for our
    # sphere must equal its minimum).
    diff = np.flatnonzero(hit & (idx != bidx))
    if diff.size:
        mine = tall[diff, idx[diff]]
        assert np.all(np.abs(mine - bt[diff]) <= TOL_REL * np.maximum(1.0, bt[diff])), diff
    assert np.array_equal(anyh, idx >= 0)
    return idx, t


def unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# -------------------------------------------------------------------------- fixtures

@pytest.fixture(scope="module")
def gas_scene() -> tuple[np.ndarray, np.ndarray]:
    f = gas(3000, 0.15, seed=3, polydispersity=0.5)[0]
    return f.positions, f.radii


def random_rays(rng: np.random.Generator, lo: np.ndarray, hi: np.ndarray, n: int
                ) -> tuple[np.ndarray, np.ndarray]:
    """Half of the origins outside the box aiming at a point in it, half inside, random d."""
    ctr = (lo + hi) / 2
    ext = np.linalg.norm(hi - lo)
    m = n // 2
    o1 = ctr + unit(rng.normal(size=(m, 3))) * ext
    aim = rng.uniform(lo, hi, size=(m, 3))
    d1 = unit(aim - o1)
    o2 = rng.uniform(lo, hi, size=(n - m, 3))
    d2 = unit(rng.normal(size=(n - m, 3)))
    return np.concatenate([o1, o2]), np.concatenate([d1, d2])


# ------------------------------------------------------------------------------ tests

@pytest.mark.parametrize("leaf_size", [1, 4, 8])
def test_structure(gas_scene, leaf_size: int) -> None:
    c, r = gas_scene
    b_lo, b_hi, b_left, b_count, items = build_bvh(c, r, leaf_size)
    k = len(b_left)
    assert b_lo.dtype == b_hi.dtype == np.float32 and b_lo.shape == b_hi.shape == (k, 3)
    assert b_left.dtype == b_count.dtype == items.dtype == np.int32
    assert np.array_equal(np.sort(items), np.arange(len(c)))
    assert b_count.max() <= leaf_size and b_count.sum() == len(c)
    internal = np.flatnonzero(b_count == 0)
    ch = b_left[internal]
    assert np.all(ch > internal) and np.all(ch + 1 < k)  # depth first: children after parent
    # Every node except the root is the child of exactly one internal node.
    seen = np.zeros(k, int)
    np.add.at(seen, ch, 1)
    np.add.at(seen, ch + 1, 1)
    assert seen[0] == 0 and np.all(seen[1:] == 1)
    for side in (ch, ch + 1):
        assert np.all(b_lo[side] >= b_lo[internal]) and np.all(b_hi[side] <= b_hi[internal])
    leaves = np.flatnonzero(b_count > 0)
    for i in leaves:
        p = items[b_left[i]: b_left[i] + b_count[i]]
        c64 = c[p].astype(np.float64)
        r64 = r[p].astype(np.float64)[:, None]
        assert np.all(b_lo[i] <= c64 - r64) and np.all(b_hi[i] >= c64 + r64)


@pytest.mark.parametrize("leaf_size", [1, 4, 8])
def test_random_rays_gas(gas_scene, leaf_size: int) -> None:
    c, r = gas_scene
    acc = make_acc(c, r, leaf_size)
    rng = np.random.default_rng(leaf_size)
    lo, hi = c.min(0), c.max(0)
    o, d = random_rays(rng, lo, hi, 3000)
    idx, _ = check(acc, o, d)
    assert 0.3 < np.mean(idx >= 0) < 1.0  # the test means something: both hits and misses


def test_rays_from_surfaces(gas_scene) -> None:
    c, r = gas_scene
    acc = make_acc(c, r)
    rng = np.random.default_rng(1)
    n = 3000
    sid = rng.integers(0, len(c), n)
    nrm = unit(rng.normal(size=(n, 3)))
    o = c[sid].astype(np.float64) + nrm * r[sid, None].astype(np.float64)
    d = unit(rng.normal(size=(n, 3)))
    d = np.where((np.sum(d * nrm, axis=1) < 0)[:, None], -d, d)  # outward hemisphere
    idx, _ = check(acc, o, d, skip=sid)
    assert np.all(idx != sid)
    assert np.mean(idx >= 0) > 0.2


def test_grazing_rays(gas_scene) -> None:
    c, r = gas_scene
    acc = make_acc(c, r)
    rng = np.random.default_rng(2)
    n = 2000
    sid = rng.integers(0, len(c), n)
    d = unit(rng.normal(size=(n, 3)))
    u = unit(np.cross(d, rng.normal(size=(n, 3))))
    c64 = c[sid].astype(np.float64)
    r64 = r[sid].astype(np.float64)[:, None]
    back = 3.0 * r64 + 1.0
    for f in (1 - 1e-7, 1 + 1e-7):
        o = c64 + u * r64 * f - d * back
        check(acc, o, d)
    # The same rays against each sphere alone: hit just inside, miss just outside.
    for f, expect_hit in ((1 - 1e-7, True), (1 + 1e-7, False)):
        for i in range(50):
            one = make_acc(c[sid[i]][None], r[sid[i]][None])
            o = c64[i] + u[i] * r64[i] * f - d[i] * back[i]
            idx, _, anyh = query(one, o[None], d[i][None])
            assert (idx[0] == 0) == expect_hit and anyh[0] == expect_hit


def test_tmax(gas_scene) -> None:
    c, r = gas_scene
    acc = make_acc(c, r)
    rng = np.random.default_rng(4)
    o, d = random_rays(rng, c.min(0), c.max(0), 3000)
    bidx, bt, _ = brute(c, r, o, d)
    hit = bidx >= 0
    o, d, bt, bidx = o[hit], d[hit], bt[hit], bidx[hit]
    below = bt * rng.uniform(0.0, 0.999, len(bt))
    idx, t, anyh = query(acc, o, d, below)
    assert np.all(idx == -1) and not anyh.any()
    above = bt * 1.001 + 1e-9
    check(acc, o, d, above)
    # Random tmax on all rays: any_hit == (closest t < tmax), via the oracle.
    o2, d2 = random_rays(rng, c.min(0), c.max(0), 2000)
    check(acc, o2, d2, rng.uniform(0.0, 30.0, 2000))


@pytest.mark.parametrize("name", ["cube4", "cracked_block"])
def test_axis_aligned_lattice(name: str) -> None:
    f = cube4()[0] if name == "cube4" else cracked_block(8, 8, 8, jitter=0.0)[0]
    c, r = f.positions, f.radii
    acc = make_acc(c, r)
    lo = c.min(0) - 1.0
    hi = c.max(0) + 1.0
    coords = [np.unique(c[:, k]) for k in range(3)]
    rays_o, rays_d = [], []
    rng = np.random.default_rng(5)
    for ax in range(3):
        a1, a2 = [k for k in range(3) if k != ax]
        # Planes through centres and the touching planes between them (tangent: ties).
        p1 = np.concatenate([coords[a1], coords[a1] + 1.0, [coords[a1][0] - 1.0]])
        p2 = np.concatenate([coords[a2], coords[a2] + 1.0, rng.uniform(lo[a2], hi[a2], 4)])
        g1, g2 = np.meshgrid(p1, p2, indexing="ij")
        m = g1.size
        for sgn in (1.0, -1.0):
            o = np.zeros((m, 3))
            o[:, a1] = g1.ravel()
            o[:, a2] = g2.ravel()
            o[:, ax] = lo[ax] - 3.0 if sgn > 0 else hi[ax] + 3.0
            dd = np.zeros((m, 3))
            dd[:, ax] = sgn
            rays_o.append(o)
            rays_d.append(dd)
        # In-plane rays with exact zero components in one axis only (diagonal in a plane).
        o = np.zeros((m, 3))
        o[:, a1] = g1.ravel()
        o[:, a2] = lo[a2] - 3.0
        o[:, ax] = rng.choice(coords[ax], m)
        dd = np.zeros((m, 3))
        dd[:, a2] = 1.0
        dd[:, a1] = rng.uniform(-0.5, 0.5, m)
        rays_o.append(o)
        rays_d.append(unit(dd))
    o = np.concatenate(rays_o)
    d = np.concatenate(rays_d)
    idx, _ = check(acc, o, d)
    assert np.mean(idx >= 0) > 0.5
    # Surface starts with outward directions inside the lattice (skip the start sphere).
    n = 2000
    sid = rng.integers(0, len(c), n)
    nrm = unit(rng.normal(size=(n, 3)))
    o = c[sid].astype(np.float64) + nrm * r[sid, None]
    d = unit(rng.normal(size=(n, 3)))
    d = np.where((np.sum(d * nrm, axis=1) < 0)[:, None], -d, d)
    check(acc, o, d, skip=sid)


def test_single_sphere() -> None:
    acc = make_acc(np.array([[1.0, 2.0, 3.0]]), np.array([0.5]))
    rng = np.random.default_rng(6)
    o, d = random_rays(rng, np.array([0.0, 1.0, 2.0]), np.array([2.0, 3.0, 4.0]), 1000)
    check(acc, o, d)
    idx, t, anyh = query(acc, np.array([[1.0, 2.0, 0.0]]), np.array([[0.0, 0.0, 1.0]]))
    assert idx[0] == 0 and abs(t[0] - 2.5) < 1e-12 and anyh[0]
    idx, t, anyh = query(acc, np.array([[1.0, 2.0, 0.0]]), np.array([[0.0, 0.0, 1.0]]), skip=0)
    assert idx[0] == -1 and np.isinf(t[0]) and not anyh[0]


def test_coincident_centres() -> None:
    n = 50
    c = np.tile([[0.5, -1.0, 2.0]], (n, 1))
    rng = np.random.default_rng(7)
    for radii in (np.ones(n), rng.uniform(0.5, 2.0, n)):
        acc = make_acc(c, radii, leaf_size=4)
        assert len(acc.b_left) > 1  # still split (at the middle) into small leaves
        o, d = random_rays(rng, c[0] - 3, c[0] + 3, 1000)
        check(acc, o, d)


def test_radius_disparity() -> None:
    rng = np.random.default_rng(8)
    small = rng.uniform(-3000, 3000, size=(2000, 3))
    big = rng.uniform(-3000, 3000, size=(5, 3))
    c = np.concatenate([small, big])
    r = np.concatenate([np.full(2000, 1e-3), np.full(5, 1e3)])
    acc = make_acc(c, r)
    o, d = random_rays(rng, c.min(0), c.max(0), 1000)
    check(acc, o, d)
    # Rays aimed exactly at small spheres (hit them unless a big one is in the way).
    o = rng.uniform(-5000, 5000, size=(1000, 3))
    d = unit(c[:1000].astype(np.float32).astype(np.float64) - o)
    idx, _ = check(acc, o, d)
    assert np.mean(idx < 2000) > 0.3


def test_flat_set() -> None:
    rng = np.random.default_rng(9)
    n = 2000
    c = np.column_stack([rng.uniform(-50, 50, n), rng.uniform(-50, 50, n), np.full(n, 7.0)])
    r = rng.uniform(0.2, 1.5, n)
    acc = make_acc(c, r)
    o, d = random_rays(rng, np.array([-50, -50, 5.0]), np.array([50, 50, 9.0]), 2000)
    check(acc, o, d)
    # Rays in the plane z = 7 with d_z exactly 0.
    o = np.column_stack([rng.uniform(-60, 60, 1000), np.full(1000, -60.0), np.full(1000, 7.0)])
    d = unit(np.column_stack([rng.uniform(-0.3, 0.3, 1000), np.ones(1000), np.zeros(1000)]))
    idx, _ = check(acc, o, d)
    assert np.mean(idx >= 0) > 0.5


def test_bad_input() -> None:
    from luxel.errors import LuxelError

    with pytest.raises(LuxelError):
        build_bvh(np.zeros((0, 3), np.float32), np.zeros(0, np.float32))
    with pytest.raises(LuxelError):
        build_bvh(np.zeros((3, 2), np.float32), np.ones(3, np.float32))
    with pytest.raises(LuxelError):
        build_bvh(np.zeros((3, 3), np.float32), np.ones(3, np.float32), leaf_size=0)
