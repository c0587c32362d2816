"""Uniform grid and BVH ray queries against brute force (tests/naive.py)."""

import numpy as np
import pytest

from luxel import accel
from luxel.scene import examples
from tests.naive import ray_spheres

KINDS = ["grid", "bvh"]


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _check(acc, o, d, c, r, skip=None, tmax=np.inf):
    idx, t = accel.closest_hit_many(acc, o, d, tmax=tmax, skip=skip)
    bi, bt = ray_spheres(o, d, c, r, skip=skip, tmax=tmax)
    same = idx == bi
    # Exact ties (two spheres touching at the hit point) may resolve either way: then t agrees.
    tie = ~same & np.isfinite(bt) & np.isclose(t, bt, rtol=1e-6, atol=1e-6)
    assert np.all(same | tie), f"{(~(same | tie)).sum()} of {len(o)} rays disagree"
    fin = np.isfinite(bt)
    np.testing.assert_allclose(t[fin], bt[fin], rtol=1e-6, atol=1e-6)
    anyh = accel.any_hit_many(acc, o, d, tmax=tmax, skip=skip)
    np.testing.assert_array_equal(anyh, bi >= 0)
    return idx


@pytest.mark.parametrize("kind", KINDS)
def test_random_rays_polydisperse_gas(kind):
    f = examples.gas(3000, 0.2, seed=1, polydispersity=0.5)[0]
    acc = accel.build(f, kind=kind)
    rng = np.random.default_rng(0)
    o = rng.uniform(-40, 40, (4000, 3))
    d = _unit(rng.normal(size=(4000, 3)))
    idx = _check(acc, o, d, f.positions, f.radii)
    assert 500 < (idx >= 0).sum() < 3900  # the test exercises both hits and misses


@pytest.mark.parametrize("kind", KINDS)
def test_rays_from_outside_towards_scene(kind):
    f = examples.gas(2000, 0.3, seed=2)[0]
    acc = accel.build(f, kind=kind)
    rng = np.random.default_rng(1)
    o = _unit(rng.normal(size=(3000, 3))) * 200.0
    target = rng.uniform(-15, 15, (3000, 3))
    _check(acc, o, _unit(target - o), f.positions, f.radii)


@pytest.mark.parametrize("kind", KINDS)
def test_rays_starting_on_surfaces(kind):
    f = examples.cracked_block(8, 8, 8, seed=3)[0]
    acc = accel.build(f, kind=kind)
    rng = np.random.default_rng(2)
    n = 4000
    s = rng.integers(0, len(f), n)
    nrm = _unit(rng.normal(size=(n, 3)))
    o = f.positions[s].astype(np.float64) + nrm * f.radii[s, None]
    # Outgoing directions: the upper hemisphere about the normal.
    d = _unit(rng.normal(size=(n, 3)))
    d = np.where(((d * nrm).sum(1) < 0)[:, None], -d, d)
    idx = _check(acc, o, d, f.positions, f.radii, skip=s)
    assert (idx >= 0).mean() > 0.3  # in a packing many such rays are blocked


@pytest.mark.parametrize("kind", KINDS)
def test_grazing_rays(kind):
    c = np.array([[0.0, 0.0, 0.0], [5.0, 0.3, -0.2], [-4.0, 2.0, 1.0]], np.float32)
    r = np.array([1.0, 0.5, 2.0], np.float32)
    acc = accel.build(c, r, kind=kind)
    rng = np.random.default_rng(3)
    o, d, expect = [], [], []
    for _ in range(600):
        k = rng.integers(0, 3)
        dd = _unit(rng.normal(size=3))
        perp = _unit(np.cross(dd, rng.normal(size=3)))
        for f, hit in ((1 - 1e-6, True), (1 + 1e-6, False)):
            # The ray's closest approach to centre k is f * r_k, far before the sphere.
            o.append(c[k] + perp * f * r[k] - dd * 50.0)
            d.append(dd)
            expect.append((k, hit))
    o = np.array(o)
    d = np.array(d)
    idx = _check(acc, o, d, c, r)
    for (k, hit), i in zip(expect, idx):
        if hit:
            assert i >= 0


@pytest.mark.parametrize("kind", KINDS)
def test_axis_aligned_rays_along_lattice_planes(kind):
    f = examples.cracked_block(6, 6, 6, jitter=0.0)[0]
    acc = accel.build(f, kind=kind)
    o, d = [], []
    coords = np.unique(f.positions[:, 0])
    for axis in range(3):
        for sign in (1.0, -1.0):
            for a in coords:
                for b in np.concatenate([coords, coords + 1.0]):  # through centres and through gaps
                    p = np.zeros(3)
                    dd = np.zeros(3)
                    dd[axis] = sign
                    others = [k for k in range(3) if k != axis]
                    p[others[0]] = a
                    p[others[1]] = b
                    p[axis] = -sign * 30.0
                    o.append(p)
                    d.append(dd)
    o = np.array(o)
    d = np.array(d)
    idx = _check(acc, o, d, f.positions, f.radii)
    # Rays through lattice centres must hit the first sphere in their row.
    assert (idx >= 0).sum() >= len(o) // 4


@pytest.mark.parametrize("kind", KINDS)
def test_tmax_and_inside_origin(kind):
    f = examples.gas(500, 0.2, seed=4)[0]
    acc = accel.build(f, kind=kind)
    rng = np.random.default_rng(5)
    o = rng.uniform(-8, 8, (3000, 3))
    d = _unit(rng.normal(size=(3000, 3)))
    tmax = rng.uniform(0.1, 6.0, 3000)
    _check(acc, o, d, f.positions, f.radii, tmax=tmax)


@pytest.mark.parametrize("kind", KINDS)
def test_degenerate_sets(kind):
    rng = np.random.default_rng(6)
    o = _unit(rng.normal(size=(500, 3))) * 50
    d = _unit(rng.uniform(-1, 1, (500, 3)) - o / 50)
    cases = [
        (np.zeros((1, 3)), np.ones(1)),  # one sphere
        (np.zeros((20, 3)), np.linspace(0.5, 2, 20)),  # all at one point
        (rng.uniform(-10, 10, (200, 3)), np.where(rng.random(200) < 0.5, 1e-3, 3.0)),  # disparity
        (np.c_[rng.uniform(-10, 10, (200, 2)), np.zeros(200)], np.ones(200)),  # flat
    ]
    for c, r in cases:
        acc = accel.build(c.astype(np.float32), r.astype(np.float32), kind=kind)
        _check(acc, o, d, c.astype(np.float32), r.astype(np.float32))


def test_huge_radius_disparity_grid_cells_bounded():
    rng = np.random.default_rng(7)
    c = rng.uniform(-1000, 1000, (2000, 3)).astype(np.float32)
    r = np.full(2000, 0.01, np.float32)
    r[0] = 900.0
    acc = accel.build(c, r, kind="grid")
    assert np.prod(acc.g_dims) <= 1 << 26
    o = rng.uniform(-1500, 1500, (1000, 3))
    d = _unit(rng.normal(size=(1000, 3)))
    _check(acc, o, d, c, r)


def test_build_rejects_unknown_kind():
    with pytest.raises(ValueError, match="unknown acceleration"):
        accel.build(examples.cube4(), kind="octree")
