"""Diffuse interreflection's default sampling (issue 17, session 9): per-particle counts by
overlaps and the texel-space shrinkage for both estimators (docs/baking.md, "The default
sampling of diffuse interreflection").

The count rule is checked against a brute-force overlap test of every pair and against plain
bakes at the counts it chooses (bit for bit); the default against exact values (an isolated
sphere under the sky is exactly 1, energy stays bounded at albedo 1) and for threads and
chunking; a store started with the defaults of before this session resumes with its own bits.
"""

from dataclasses import replace

import numpy as np
import pytest
import zarr

from luxel import accel
from luxel.baking import (AmbientOcclusion, BakeError, DiffuseInterreflection, Recipe, bake,
                          bake_to_store, neighbours_for)
from luxel.baking.chunks import di_particle_counts
from luxel.baking.recipe import DEFAULT_DI_SAMPLING
from luxel.scene import Frame, examples
from luxel.store import create
from luxel.store import open as open_store


DI = DiffuseInterreflection(2, 0.8)


def test_recipe_fields():
    for est in ("gather", "path"):
        r = Recipe(DiffuseInterreflection(3), estimator=est)
        s, pre, rule, kappa = DEFAULT_DI_SAMPLING[est]
        assert (r.samples, r.prepass_samples, r.counts, r.denoise) == (s, pre, rule, kappa)
        p = r.params()
        assert (p["counts"], p["denoise"]) == (rule, kappa)
        assert Recipe.from_params(p) == r
    r = Recipe(DiffuseInterreflection(3))
    assert (r.estimator, r.samples, r.prepass_samples) == ("gather", 13, 4)
    pre = r.prepass()
    assert (pre.samples, pre.counts, pre.denoise) == (4, "overlaps", 0.0)
    # The defaults of before this session, recorded without the fields: the plain estimator.
    old = {k: v for k, v in r.params().items() if k not in ("counts", "denoise")}
    old.update(samples=20, prepass_samples=6)
    assert Recipe.from_params(old) == Recipe(DiffuseInterreflection(3), samples=20,
                                             prepass_samples=6)
    # Any of the sampling fields given: the plain estimator's counts for the rest.
    plain = Recipe(DiffuseInterreflection(3), samples=20)
    assert (plain.prepass_samples, plain.counts, plain.denoise) == (6, "uniform", 0.0)
    assert plain.params().keys().isdisjoint({"counts", "denoise"})
    assert Recipe(DiffuseInterreflection(3), estimator="path", denoise=0.0).samples == 40
    assert Recipe(DiffuseInterreflection(0)).counts == "uniform"  # AO-like: one ray
    with pytest.raises(BakeError, match="is for diffuse interreflection"):
        Recipe(AmbientOcclusion(), counts="overlaps")
    with pytest.raises(BakeError, match="is for ambient occlusion"):
        Recipe(DiffuseInterreflection(3), counts="neighbours")


def test_count_rule_follows_the_overlaps():
    f = examples.gas(300, 0.15, seed=3)[0]
    acc = accel.build(f)
    nb = neighbours_for(acc, DI)
    r = Recipe(DI, 8, 13, "path", counts="overlaps", denoise=1.0)
    counts, kappa = di_particle_counts(acc, nb, r, 0, len(f))
    c = np.asarray(f.positions, np.float64)
    rad = np.asarray(f.radii, np.float64)
    d = np.linalg.norm(c[:, None] - c[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    ov = (d < rad[:, None] + rad[None]).any(axis=1)
    assert 0 < ov.sum() < len(f)
    np.testing.assert_array_equal(counts, np.where(ov, 20, 13))
    np.testing.assert_array_equal(kappa, np.where(ov, 0.0, 1.0))
    # A chunk's answer is its particles' answer.
    c2, k2 = di_particle_counts(acc, nb, r, 17, 130)
    np.testing.assert_array_equal(c2, counts[17:130])
    np.testing.assert_array_equal(k2, kappa[17:130])


def test_count_rule_bakes_the_bits_of_plain_bakes_at_its_counts():
    # Unshrunk, each particle gets the bits of a plain bake at its count (the first points
    # of the same Sobol' set; the refit of partly buried ones keeps the plain weight).
    f = examples.gas(120, 0.2, seed=5)[0]
    acc = accel.build(f)
    nb = neighbours_for(acc, DI)
    r = Recipe(DI, 8, 6, "path", seed=2, counts="overlaps", denoise=0.0)
    want = di_particle_counts(acc, nb, r, 0, len(f))[0]
    got = bake(f, r, progress=False).textures
    assert set(want) == {6, 9}
    for s in (6, 9):
        plain = bake(f, Recipe(DI, 8, s, "path", seed=2), progress=False).textures
        np.testing.assert_array_equal(got[want == s], plain[want == s])


@pytest.mark.parametrize("estimator", ["gather", "path"])
def test_default_is_deterministic_and_exact_where_it_must_be(estimator):
    f = examples.cracked_block(5, 4, 3, seed=4)
    r = Recipe(DI, 8, estimator=estimator, seed=11)
    a = bake(f, r, threads=1, chunk_size=4096, progress=False).textures
    b = bake(f, r, threads=2, chunk_size=7, progress=False).textures
    np.testing.assert_array_equal(a, b)
    # An isolated sphere under the sky: exactly 1 everywhere, shrunk or not.
    one = bake(Frame(np.zeros((1, 3), np.float32), np.ones(1, np.float32)), r,
               progress=False).textures
    np.testing.assert_array_equal(one, 1.0)
    # Energy: at albedo 1 nothing exceeds the sky (the shrinkage moves towards a mean of
    # values that are each <= 1), and more bounces only add light. A packing with gaps: no
    # overlaps, so every particle is shrunk (the refit of buried texels may overshoot).
    g = examples.packing(4, 4, 3, radius=0.9)[0]
    means = []
    for bounces in (1, 3):
        w = bake(g, replace(r, model=DiffuseInterreflection(bounces, 1.0)),
                 progress=False).textures
        assert w.max() <= 1.0 + 1e-6
        means.append(float(w.mean()))
    assert means[0] < means[1]


@pytest.mark.parametrize("started", [dict(samples=20, prepass_samples=6),
                                     dict(samples=40, estimator="path")])
def test_store_with_the_old_defaults_resumes_with_its_own_bits(tmp_path, started, capsys):
    # A bake started by the defaults of before this session (gather 6 + 20, path 40, plain)
    # and interrupted: rerun with today's defaults, it continues with its own, bit for bit.
    f = examples.cracked_block(4, 4, 3, seed=0)
    kw = dict(resolution=4, chunk_size=16)
    ref = tmp_path / "ref.zarr"
    create(ref, f)
    bake_to_store(ref, DI, progress=False, **started, **kw)
    want = open_store(ref).plts(0)
    out = tmp_path / "out.zarr"
    create(out, f)
    bake_to_store(out, DI, progress=False, **started, **kw)
    zarr.open_group(out / "frames" / "00000" / "plts", mode="r+")["done"][1] = False
    res = bake_to_store(out, DI, progress=True, **kw)  # the defaults
    assert res["chunks_baked"] == 1
    assert "continuing with those" in capsys.readouterr().err
    got = open_store(out).plts(0)
    np.testing.assert_array_equal(got.textures, want.textures)
    assert got.params == want.params
    assert "counts" not in got.params and "denoise" not in got.params
