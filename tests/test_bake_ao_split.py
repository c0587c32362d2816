"""AO's split estimator (issue 17, baking/_ao_split.py): near caps exactly, far rays pooled.

Checked against independent truth: the sphere's form factor against a brute-force Monte Carlo
count of cosine-weighted directions; a bake of two separated spheres against the analytic AO
(r/d)^2 cos(beta) (DESIGN.md's oracle, with the horizon-clipped form where the occluder dips
below it) integrated over each texel; an isolated sphere is exactly 1; and the bits are
independent of threads and chunking. The recipes recorded before this estimator existed keep
their bits (golden digests of the session 8 code, commit 5ce4a08)."""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest

from luxel import accel
from luxel.baking import AmbientOcclusion, Recipe, bake, chunk_textures, neighbours_for
from luxel.baking._ao_split import near_free, sphere_form_factor
from luxel.scene import Frame, Scene, examples


@pytest.mark.parametrize("h", [1.0005, 1.05, 1.4, 3.0])
def test_sphere_form_factor_against_a_direction_count(h):
    m = 1200  # a midpoint grid in the unit square, mapped to cosine-weighted directions
    g = (np.arange(m) + 0.5) / m
    u0, u1 = (x.ravel() for x in np.meshgrid(g, g, indexing="ij"))
    rr = np.sqrt(u0)
    d = np.stack([rr * np.cos(2 * np.pi * u1), rr * np.sin(2 * np.pi * u1),
                  np.sqrt(1 - u0)], 1)  # cosine-weighted about +z
    for phi in (0.0, 0.7, 1.3, 1.57, 1.9, 2.4):
        c = h * np.array([math.sin(phi), 0.0, math.cos(phi)])  # unit sphere's centre
        b = d @ c
        mc = np.mean((b > 0) & (b * b - (h * h - 1) >= 0))
        f = sphere_form_factor(h, math.cos(phi))
        assert abs(f - mc) < 1e-3, (h, phi, f, mc)
    # Wholly above the horizon: (r/d)^2 cos(beta).
    assert sphere_form_factor(2.0, 0.9) == pytest.approx(0.9 / 4.0, rel=1e-12)


def test_near_free_sums_disjoint_caps_and_refuses_overlapping_ones():
    o = np.array([0.0, 0.0, 1.0])
    rel = np.array([[0.0, 0.0, 4.0], [3.0, 0.0, 2.0]])  # two small caps far apart
    r = np.array([1.0, 0.5])
    got = near_free(rel[:, 0], rel[:, 1], rel[:, 2], r, 0, 2, *o, 0.0, 0.0, 1.0)
    want = 1.0
    for c, rk in zip(rel, r):
        a = c - o
        dd = np.linalg.norm(a)
        want -= sphere_form_factor(dd / rk, a[2] / dd)
    assert got == pytest.approx(want, abs=1e-12)
    rel2 = np.array([[0.0, 0.0, 4.0], [0.3, 0.0, 6.0]])  # the second behind the first
    assert near_free(rel2[:, 0], rel2[:, 1], rel2[:, 2], r, 0, 2, *o, 0.0, 0.0, 1.0) == -1.0


def _texel_truth(dist, res, m=24):
    """Analytic AO of sphere 0 of a unit pair at centre distance ``dist`` along +x, each
    texel the mean over an m x m midpoint grid of its area (uniform in z and phi), and
    whether any of those points lies inside sphere 1 (then NaN)."""
    out = np.empty((res, res))
    c1 = np.array([dist, 0.0, 0.0])
    for i in range(res):
        zt, zb = math.cos(math.pi * i / res), math.cos(math.pi * (i + 1) / res)
        for j in range(res):
            acc = 0.0
            for a in range(m):
                z = zt + (zb - zt) * (a + 0.5) / m
                s = math.sqrt(max(0.0, 1 - z * z))
                for b in range(m):
                    ph = 2 * math.pi * (j + (b + 0.5) / m) / res
                    x = np.array([s * math.cos(ph), s * math.sin(ph), z])
                    v = c1 - x
                    dd = np.linalg.norm(v)
                    if dd < 1.0:
                        acc = math.nan
                    else:
                        acc += 1.0 - sphere_form_factor(dd, float(v @ x) / dd)
            out[i, j] = acc / (m * m)
    return out


def test_overlapping_pair_against_the_analytic_ao():
    # Partly buried particles get their near caps exactly: away from the intersection curve
    # (texels with no buried point, and not next to one) only the texel-area noise is left.
    res = 8
    f = Frame(np.array([[0, 0, 0], [1.6, 0, 0]], np.float32), np.ones(2, np.float32))
    truth = _texel_truth(1.6, res)
    bur = np.isnan(truth)
    near = bur | np.roll(bur, 1, 1) | np.roll(bur, -1, 1)
    near[1:] |= near[:-1].copy()
    near[:-1] |= near[1:].copy()
    clear = ~near
    assert clear.sum() > 30 and bur.any()
    split = bake(f, Recipe(AmbientOcclusion(), res, 8, counts="uniform", denoise=0.0,
                           ao_estimator="split"), progress=False).textures[0]
    rays = bake(f, Recipe(AmbientOcclusion(), res, 8, counts="uniform", denoise=0.0),
                progress=False).textures[0]
    e_split = np.abs(split - truth)[clear].max()
    e_rays = np.abs(rays - truth)[clear].max()
    assert e_split < 0.02 and e_split < e_rays / 5, (e_split, e_rays)
    assert np.abs(split - truth)[clear].mean() < 0.003
    # The default recipe on the same pair: its shrinkage is off here (every far ray escapes).
    d = bake(f, Recipe(AmbientOcclusion(), res), progress=False).textures[0]
    assert np.abs(d - truth)[clear].mean() < 0.003
    # A separated pair has no partly buried particle: the split estimator pools the far
    # rays (none blocked here), and the near cap keeps its direction noise.
    g = Frame(np.array([[0, 0, 0], [2.5, 0, 0]], np.float32), np.ones(2, np.float32))
    sep = bake(g, Recipe(AmbientOcclusion(), res, 64, counts="uniform", denoise=0.0,
                         ao_estimator="split"), progress=False).textures[0]
    assert np.abs(sep - _texel_truth(2.5, res, 12)).max() < 0.08


def test_isolated_sphere_is_one_and_bits_do_not_depend_on_threads_or_chunks():
    one = bake(Frame(np.zeros((1, 3), np.float32), np.ones(1, np.float32)),
               Recipe(AmbientOcclusion(), 8), progress=False)
    np.testing.assert_array_equal(one.textures, 1.0)
    f = Scene(examples.gas(300, 0.15, seed=2)[0])
    r = Recipe(AmbientOcclusion(), 8, seed=5)
    assert r.ao_estimator == "split"
    a = bake(f, r, threads=1, chunk_size=4096, progress=False).textures
    b = bake(f, r, threads=2, chunk_size=7, progress=False).textures
    np.testing.assert_array_equal(a, b)
    acc = accel.build(f[0])
    nb = neighbours_for(acc, r.model)
    c = np.concatenate([chunk_textures(acc, r, p, p + 1, nb)[0] for p in range(20, 30)])
    np.testing.assert_array_equal(c, a[20:30])


#: sha256[:16] of the textures of /tmp-free scenes baked by commit 5ce4a08 (session 8) with
#: Recipe(AmbientOcclusion(), 8, seed=3) (its default: 24 by neighbours, shrinkage 0.5) and
#: with samples=36 (the plain estimator), one thread.
GOLDEN = {
    "{}": {"block": "51482b157df8648e", "pair": "2716c0f728885b29",
           "clusters": "ad29e452e8911467"},
}


def _digests(**kw):
    out = {}
    for name, f in (("block", examples.cracked_block(6, 5, 4, seed=4)),
                    ("pair", examples.pair(1.6)),
                    ("clusters", examples.clusters(600, 3, box=200.0))):
        t = bake(f, Recipe(AmbientOcclusion(), 8, seed=3, **kw), progress=False,
                 threads=1).textures
        out[name] = hashlib.sha256(np.ascontiguousarray(t).tobytes()).hexdigest()[:16]
    return out


def test_session_8_recipes_keep_their_bits():
    # Session 8's default, as its stores record it (no ao_estimator): the "rays" estimator.
    p = Recipe(AmbientOcclusion(), 8, seed=3, ao_estimator="rays").params()
    assert "ao_estimator" not in p and (p["samples"], p["counts"], p["denoise"]) == (
        24, "neighbours", 0.5)
    assert Recipe.from_params(p).ao_estimator == "rays"
    assert _digests(ao_estimator="rays") == GOLDEN["{}"]


def test_session_8_store_resumes_with_its_own_sampling(tmp_path):
    from luxel.baking import bake_frame, bake_to_store
    from luxel.store import create
    from luxel.store import open as open_store

    scene = examples.cracked_block(4, 4, 3, seed=0)
    old = Recipe(AmbientOcclusion(), 4, ao_estimator="rays")  # session 8's default
    ref = create(tmp_path / "ref.zarr", scene)
    bake_to_store(ref, old, chunk_size=8, progress=False)
    st = create(tmp_path / "part.zarr", scene)
    w = st.begin_bake(0, old, n=len(scene[0]), res=4, dtype="uint8", scale=1.0, chunk_size=8)
    w.write_chunk(0, bake_frame(scene[0], old)[:8])  # interrupted after one chunk
    res = bake_to_store(st, AmbientOcclusion(), 4, chunk_size=8, progress=False)
    assert res["recipe"] == old
    got = open_store(st.path).plts(0, decode=False)
    np.testing.assert_array_equal(got.textures,
                                  open_store(ref.path).plts(0, decode=False).textures)
    assert "ao_estimator" not in got.params
    # And a new default bake records its estimator.
    new = create(tmp_path / "new.zarr", scene)
    bake_to_store(new, AmbientOcclusion(), 4, chunk_size=8, progress=False)
    assert open_store(new.path).plts(0, decode=False).params["ao_estimator"] == "split"


def test_cli_ao_estimator(tmp_path, capsys):
    from luxel.cli import main
    from luxel.store import open as open_store

    f = examples.cracked_block(3, 3, 2, seed=0)[0]
    inp = tmp_path / "in.npz"
    np.savez(inp, positions=f.positions, radii=f.radii)
    assert main(["bake", str(inp), "-o", str(tmp_path / "r.zarr"), "--res", "4",
                 "--ao-estimator", "rays", "-q"]) == 0
    p = open_store(tmp_path / "r.zarr").plts(0, decode=False).params
    assert p["samples"] == 24 and "ao_estimator" not in p
    # Rerun with the defaults: continues with the store's own estimator, and says so.
    assert main(["bake", str(inp), "-o", str(tmp_path / "r.zarr"), "--res", "4"]) == 0
    assert "--ao-estimator rays" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["bake", str(inp), "-o", str(tmp_path / "d.zarr"), "--model", "di",
              "--ao-estimator", "split", "-q"])
    assert "--ao-estimator is for --model ao" in capsys.readouterr().err
