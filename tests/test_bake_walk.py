"""AO's escaping rays walk their own structure (baking/walk.py); the neighbour test without
the square root (``nb_query`` with tmax = inf): both give the same bits as before."""

from __future__ import annotations

import math

import numpy as np

from luxel import accel
from luxel.accel import BVHAccel, GridAccel
from luxel.baking import AmbientOcclusion, Recipe, chunk_textures, neighbours_for
from luxel.baking._neighbour_rays import INSIDE, nb_query
from luxel.baking.walk import AOLists, ao_walk
from luxel.scene import examples


def test_clustered_frame_walks_a_grid_with_the_bvh_bits():
    f = examples.clusters(3000, 4, box=300.0)[0]
    acc = accel.build(f)
    assert isinstance(acc, BVHAccel)
    nb = neighbours_for(acc, AmbientOcclusion())
    assert isinstance(nb, AOLists) and isinstance(nb.walk, GridAccel)
    r = Recipe(AmbientOcclusion(), 8)
    idx = np.linspace(0, len(f) - 1, 24).astype(int)
    via_bvh = AOLists(*nb.lists, acc)  # the structure walked before session 9
    for p in idx:
        a = chunk_textures(acc, r, int(p), int(p) + 1, nb)[0]
        b = chunk_textures(acc, r, int(p), int(p) + 1, via_bvh)[0]
        np.testing.assert_array_equal(a, b)
    # Lists built without neighbours_for walk the same grid.
    np.testing.assert_array_equal(chunk_textures(acc, r, 5, 9, nb.lists)[0],
                                  chunk_textures(acc, r, 5, 9, nb)[0])


def test_walk_of_a_grid_frame_is_its_grid():
    acc = accel.build(examples.cracked_block(6, 6, 4)[0])
    assert ao_walk(acc) is acc


def _brute(rel, rad, o, d, tmax):
    """NumPy oracle of nb_query: INSIDE, 1 (a neighbour met at 0 <= t < tmax) or 0."""
    a = rel - o
    c = (a * a).sum(1) - rad * rad
    if (c <= -1e-9 * rad * rad).any():  # ON_SURFACE tolerance, well inside
        return INSIDE
    b = a @ d
    disc = b * b - c
    t0 = b - np.sqrt(np.maximum(disc, 0.0))
    return int(((disc >= 0) & (b > 0) & (t0 < tmax)).any())


def test_nb_query_open_matches_the_finite_form_and_an_oracle():
    rng = np.random.default_rng(3)
    k = 9
    rel = rng.normal(size=(k, 3)) * 2.2
    rad = rng.uniform(0.3, 1.2, k)
    seen = set()
    for _ in range(3000):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        if d @ n < 0:
            d = -d
        o = n.copy()
        q_inf = nb_query(rel[:, 0], rel[:, 1], rel[:, 2], rad, 0, k, *o, *d, math.inf)
        q_big = nb_query(rel[:, 0], rel[:, 1], rel[:, 2], rad, 0, k, *o, *d, 1e300)
        assert q_inf == q_big == _brute(rel, rad, o, d, math.inf)
        seen.add(q_inf)
    assert seen == {0, 1, INSIDE}
