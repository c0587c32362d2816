"""AO's default sampling (issue 17): per-particle sample counts from the neighbour lists and
the texel-space shrinkage (docs/baking.md, "The default sampling").

The count rule is checked against a brute-force count of neighbours and against plain bakes at
the counts it chooses (bit for bit); the shrinkage against a NumPy transcription of its
formula, for its invariants (a constant texture stays, an isolated sphere stays exactly 1,
buried texels are left alone) and for the bias it adds on a noisy constant field; both for
threads and chunking; and a store recorded without the new fields resumes with its own bits.
"""

from dataclasses import replace

import numpy as np
import pytest

from luxel import accel
from luxel.baking import (AmbientOcclusion, BakeError, DiffuseInterreflection, Recipe, bake,
                          bake_to_store, neighbours_for)
from luxel.baking._denoise import shrink
from luxel.baking.chunks import particle_counts
from luxel.scene import Frame, examples
from luxel.store import create
from luxel.store import open as open_store


def _shrink_oracle(t, free, samples, kappa, scale=1.0):
    """The shrinkage of luxel.baking._denoise, written out texel by texel in NumPy."""
    h, w = t.shape
    t = t.astype(np.float64)
    out = t.copy()
    near = free.copy()  # a buried texel and its 8 neighbours keep their values
    for i, j in zip(*np.nonzero(free)):
        for di in (-1, 0, 1):
            near[min(max(i + di, 0), h - 1), (j + np.arange(-1, 2)) % w] = True
    for i in range(h):
        for j in range(w):
            if near[i, j]:
                continue
            num = den = 0.0
            for di, wi in ((-1, 1), (0, 2), (1, 1)):
                for dj, wj in ((-1, 1), (0, 2), (1, 1)):
                    ii, jj = min(max(i + di, 0), h - 1), (j + dj) % w
                    if not free[ii, jj]:
                        num += wi * wj * t[ii, jj]
                        den += wi * wj
            b = num / den
            pb = min(max(b, 0.0), scale)
            s2 = kappa * pb * (scale - pb) / samples
            g = s2 / (s2 + (t[i, j] - b) ** 2 + 1e-12)
            out[i, j] = t[i, j] + g * (b - t[i, j])
    return out.astype(np.float32)


@pytest.mark.parametrize("h, w, nfree", [(16, 16, 0), (16, 16, 40), (8, 4, 5), (3, 2, 1)])
def test_shrink_matches_its_formula(h, w, nfree):
    rng = np.random.default_rng(h * w + nfree)
    t = rng.binomial(24, rng.uniform(0, 1, (h, w)) ** 2).astype(np.float32) / 24
    free = np.zeros((h, w), bool)
    free.flat[rng.choice(h * w, nfree, replace=False)] = True
    got = t.copy()
    shrink(got, free, 24, 0.5, 1.0)
    np.testing.assert_allclose(got, _shrink_oracle(t, free, 24, 0.5), rtol=0, atol=2e-7)
    np.testing.assert_array_equal(got[free], t[free])  # buried texels are the refit's
    if nfree == 0:
        assert not np.array_equal(got, t)
    kept = t.copy()
    shrink(kept, free, 24, 0.0, 1.0)
    np.testing.assert_array_equal(kept, t)  # kappa 0: the plain means


def test_shrink_keeps_constants_and_is_nearly_unbiased_on_a_noisy_constant():
    for c in (0.0, 0.3, 1.0):
        t = np.full((16, 16), c, np.float32)
        shrink(t, np.zeros((16, 16), bool), 24, 0.5, 1.0)
        np.testing.assert_allclose(t, c, atol=1e-7)
    # Texel means of 24 independent Bernoulli(0.3) samples: the shrinkage lowers the error
    # and adds a bias far below the bar's noise (0.46 / sqrt(49) = 0.065).
    rng = np.random.default_rng(3)
    t = (rng.binomial(24, 0.3, (400, 16, 16)) / 24).astype(np.float32)
    s = t.copy()
    free = np.zeros((16, 16), bool)
    for k in range(len(s)):
        shrink(s[k], free, 24, 0.5, 1.0)
    assert abs(float(s.mean()) - 0.3) < 0.004
    assert np.sqrt(np.mean((s - 0.3) ** 2)) < 0.8 * np.sqrt(np.mean((t - 0.3) ** 2))


def _neighbour_count(f: Frame) -> np.ndarray:
    """Spheres whose surface is within one mean radius of each particle's (brute force)."""
    c = np.asarray(f.positions, np.float64)
    r = np.asarray(f.radii, np.float64)
    gap = np.linalg.norm(c[:, None] - c[None], axis=2) - r[:, None] - r[None, :]
    np.fill_diagonal(gap, np.inf)
    return (gap <= r.mean()).sum(axis=1)


def _layer() -> Frame:
    """A 5x5 square layer of unit spheres 2.1 apart (no overlaps; within one radius of each
    other's surface: 3 neighbours at a corner, 5 on an edge, 8 inside) and 3 isolated ones."""
    g = np.stack(np.meshgrid(np.arange(5), np.arange(5), indexing="ij"), -1).reshape(-1, 2)
    p = np.zeros((28, 3))
    p[:25, :2] = 2.1 * g
    p[25:] = [(40.0, 0, 0), (0, 40.0, 0), (0, 0, 40.0)]
    return Frame(p.astype(np.float32), np.ones(28, np.float32))


def test_count_rule_follows_the_neighbours():
    f = _layer()
    k = _neighbour_count(f)
    assert (k < 3).any() and ((k >= 3) & (k < 6)).any() and (k >= 6).any()
    acc = accel.build(f)
    r = Recipe(AmbientOcclusion(), ao_estimator="rays")  # session 8's default sampling
    assert (r.samples, r.counts, r.denoise) == (24, "neighbours", 0.5)
    got = particle_counts(acc, neighbours_for(acc, r.model), r, 0, len(f))
    np.testing.assert_array_equal(got, np.where(k >= 6, 16, np.where(k >= 3, 20, 24)))
    r30 = replace(r, samples=30)
    np.testing.assert_array_equal(particle_counts(acc, neighbours_for(acc, r.model), r30, 5, 20),
                                  np.where(k >= 6, 20, np.where(k >= 3, 25, 30))[5:20])
    assert (particle_counts(acc, neighbours_for(acc, r.model), replace(r, counts="uniform"), 0, 9)
            == 24).all()
    # The split estimator's default (session 9): 8 / 10 / 16 by neighbours.
    d = Recipe(AmbientOcclusion())
    assert (d.samples, d.counts, d.denoise, d.ao_estimator) == (8, "neighbours", 0.5, "split")
    np.testing.assert_array_equal(particle_counts(acc, neighbours_for(acc, d.model), d, 0, len(f)),
                                  np.where(k >= 6, 16, np.where(k >= 3, 10, 8)))


def test_partly_buried_particles_with_many_neighbours_are_not_shrunk():
    from luxel.baking.chunks import overlapping, particle_denoise

    f = examples.packing(4, 4, 3, radius=1.0, spacing=1.8, jitter=0.05)[0]  # all overlap
    pair = examples.pair(1.6)[0]
    r = Recipe(AmbientOcclusion(), ao_estimator="rays")
    for frame, k_want, counts, kappa in ((f, None, None, None), (pair, 1, 24, 0.5)):
        acc = accel.build(frame)
        nb = neighbours_for(acc, r.model)
        n = len(frame)
        c = np.asarray(frame.positions, np.float64)
        d = np.linalg.norm(c[:, None] - c[None], axis=2)
        np.fill_diagonal(d, np.inf)
        np.testing.assert_array_equal(overlapping(acc, nb, 0, n), (d < 2.0).any(axis=1))
        k = _neighbour_count(frame)
        got_c = particle_counts(acc, nb, r, 0, n)
        got_k = particle_denoise(acc, nb, r, 0, n)
        if k_want is None:
            np.testing.assert_array_equal(got_c, np.where(k >= 6, 20, 28))
            assert (got_k == 0.0).all() and (k >= 3).all()
        else:
            assert (k == k_want).all() and (got_c == counts).all() and (got_k == kappa).all()


def test_count_rule_bakes_the_bits_of_plain_bakes_at_its_counts():
    f = _layer()
    k = _neighbour_count(f)
    want = np.where(k >= 6, 16, np.where(k >= 3, 20, 24))
    got = bake(f, Recipe(AmbientOcclusion(), 8, 24, counts="neighbours", denoise=0.0),
               progress=False).textures
    for s in (16, 20, 24):
        plain = bake(f, AmbientOcclusion(), resolution=8, samples=s, progress=False).textures
        np.testing.assert_array_equal(got[want == s], plain[want == s])


def test_default_sampling_is_deterministic():
    f = examples.cracked_block(6, 5, 4, seed=4)
    r = Recipe(AmbientOcclusion(), 8, seed=11)
    a = bake(f, r, threads=1, chunk_size=4096, progress=False).textures
    b = bake(f, r, threads=2, chunk_size=7, progress=False).textures
    np.testing.assert_array_equal(a, b)
    plain = bake(f, replace(r, denoise=0.0), progress=False).textures
    assert not np.array_equal(a, plain)
    # An isolated sphere under the sky: exactly 1 everywhere, shrunk or not.
    one = bake(Frame(np.zeros((1, 3), np.float32), np.ones(1, np.float32)), r, progress=False)
    np.testing.assert_array_equal(one.textures, 1.0)


def test_recipe_fields():
    r = Recipe(AmbientOcclusion(), ao_estimator="rays")
    p = r.params()
    assert (p["samples"], p["counts"], p["denoise"]) == (24, "neighbours", 0.5)
    assert Recipe.from_params(p) == r
    # Only samples given: the plain estimator, recorded as before the fields existed.
    plain = Recipe(AmbientOcclusion(), samples=36)
    assert (plain.counts, plain.denoise) == ("uniform", 0.0)
    assert "counts" not in plain.params() and "denoise" not in plain.params()
    assert Recipe(AmbientOcclusion(), counts="uniform", denoise=0).samples == 36
    # A recorded recipe without the fields (a store made before them) is the plain one.
    old = {k: v for k, v in p.items() if k not in ("counts", "denoise")}
    assert Recipe.from_params(old) == Recipe(AmbientOcclusion(), samples=24)
    for kw, match in ((dict(counts="octants"), "counts must be"),
                      (dict(denoise=-1.0), "denoise must be"),
                      (dict(denoise="a"), "denoise must be")):
        with pytest.raises(BakeError, match=match):
            Recipe(AmbientOcclusion(), **kw)
    with pytest.raises(BakeError, match="for ambient occlusion"):
        Recipe(DiffuseInterreflection(), counts="neighbours")
    assert Recipe(DiffuseInterreflection(), samples=20).params().keys().isdisjoint(
        {"counts", "denoise"})
    di = Recipe(DiffuseInterreflection(), denoise=0.5)
    assert di.params()["denoise"] == 0.5 and di.prepass().denoise == 0.0


def test_store_recorded_without_the_fields_resumes_with_its_own_bits(tmp_path):
    scene = examples.cracked_block(4, 4, 3, seed=0)
    old = Recipe(AmbientOcclusion(), 4, samples=36)  # what the defaults were before
    ref = create(tmp_path / "ref.zarr", scene)
    bake_to_store(ref, old, chunk_size=8, progress=False)
    st = create(tmp_path / "part.zarr", scene)
    w = st.begin_bake(0, old, n=len(scene[0]), res=4, dtype="uint8", scale=1.0, chunk_size=8)
    full = open_store(ref.path).plts(0, decode=False).textures
    from luxel.baking import bake_frame

    tex = bake_frame(scene[0], old)
    w.write_chunk(0, tex[:8])  # one chunk done, as an interrupted old bake left it
    # The keyword form with the default sampling adopts the store's own (36, uniform, 0).
    res = bake_to_store(st, AmbientOcclusion(), 4, chunk_size=8, progress=False)
    n_chunks = -(-len(scene[0]) // 8)
    assert res["recipe"] == old and res["chunks_baked"] == n_chunks - 1
    got = open_store(st.path).plts(0, decode=False)
    np.testing.assert_array_equal(got.textures, full)
    assert "counts" not in got.params and "denoise" not in got.params
