"""The gather estimator of diffuse interreflection (a (B-1)-bounce pre-pass, then one ray per
sample and a bilinear lookup), against truth that does not come from its kernel: the exact
identity for a constant pre-pass, a brute-force NumPy gather, the path tracer's converged
answer, and kill/resume across both passes."""

import numpy as np
import pytest
import zarr

from luxel.baking import (AmbientOcclusion, BakeError, DiffuseInterreflection, Recipe, Sun,
                        as_prepass, bake, bake_to_store, gather_chunk_textures, neighbours_for)
from luxel import accel
from luxel.baking.recipe import DEFAULT_DI_SAMPLING
from luxel.scene import Frame, examples
from luxel.store import StoreError, create
from luxel.store import open as open_store
from tests.naive import clear_texels, gather_monte_carlo


def test_params_record_the_estimator_and_both_sample_counts():
    f = examples.cube4()
    p = bake(f, DiffuseInterreflection(bounces=2), resolution=4, progress=False).params
    s, pre, _, _ = DEFAULT_DI_SAMPLING["gather"]
    assert (p["estimator"], p["samples"], p["prepass_samples"]) == ("gather", s, pre)
    p = bake(f, DiffuseInterreflection(bounces=2), resolution=4, samples=8, prepass_samples=3,
             progress=False).params
    assert (p["samples"], p["prepass_samples"]) == (8, 3)
    p = bake(f, DiffuseInterreflection(bounces=2), resolution=4, estimator="path",
             progress=False).params
    assert p["estimator"] == "path" and p["samples"] == DEFAULT_DI_SAMPLING["path"][0]
    assert "prepass_samples" not in p
    p = bake(f, AmbientOcclusion(), resolution=4, progress=False).params
    assert "estimator" not in p and "prepass_samples" not in p


@pytest.mark.parametrize("kw, match", [
    (dict(estimator="photon"), "estimator"),
    (dict(prepass_samples=0), "prepass_samples"),
    (dict(estimator="path", prepass_samples=4), "prepass_samples"),
])
def test_bad_estimator_parameters(kw, match):
    with pytest.raises(BakeError, match=match):
        bake(examples.cube4(), DiffuseInterreflection(), progress=False, **kw)


def test_estimator_rules():
    f = examples.cube4()
    with pytest.raises(BakeError, match="pre-pass"):
        bake(f, DiffuseInterreflection(bounces=0), prepass_samples=4, progress=False)
    with pytest.raises(BakeError, match="diffuse interreflection"):
        bake(f, AmbientOcclusion(), estimator="gather", progress=False)
    # 0 bounces: one estimator (a single ray per sample), spelled "path", AO's sample count.
    p = bake(f, DiffuseInterreflection(bounces=0), resolution=4, progress=False).params
    assert (p["estimator"], p["samples"]) == ("path", 36) and "prepass_samples" not in p
    # A sun too bright for the pre-pass's float16 is refused up front, not as inf later.
    with pytest.raises(BakeError, match="float16"):
        bake(f, DiffuseInterreflection(sun=Sun((0, 0, 1), irradiance=1e6)), progress=False)
    bake(f, DiffuseInterreflection(bounces=1, sun=Sun((0, 0, 1), irradiance=1e6)),
         resolution=4, samples=2, estimator="path", progress=False)


def test_constant_prepass_is_exact():
    # With T_{B-1} = c everywhere the bilinear weights sum to 1, so every sample adds sky (1)
    # if it escapes and albedo * c if it hits: T = AO + albedo * c * (1 - AO), with AO from
    # the same sample pattern (same seed) — an identity, texel by texel (for spheres that do
    # not overlap: a point buried in another sphere gets nothing from either).
    g = np.stack(np.meshgrid(*[np.arange(4) * 2.1] * 3, indexing="ij"), -1).reshape(-1, 3)
    f = Frame(g + np.random.default_rng(0).uniform(-0.04, 0.04, g.shape), 1.0)
    acc = accel.build(f)
    m = DiffuseInterreflection(bounces=1, albedo=0.7)
    nb = neighbours_for(acc, m)
    c = 0.375
    prev = np.full((len(f), 8, 8), c, np.float32)
    got, rays = gather_chunk_textures(acc, m, 0, len(f), 8, 16, 5, prev, neighbours=nb)
    ao = bake(f, AmbientOcclusion(), resolution=8, samples=16, seed=5, progress=False).textures
    np.testing.assert_allclose(got, ao + 0.7 * c * (1 - ao), atol=1e-6)
    assert rays == len(f) * 64 * 16  # one ray per sample without a sun
    assert 0.2 < ao.mean() < 0.9  # the lattice occludes: the identity is not vacuous


def test_bake_is_prepass_then_gather():
    # bake() = the pre-pass (the recipe's own seed, path traced, rounded to float16), then the
    # gather over it: composed by hand from the public pieces, the same bits.
    f = examples.cracked_block(4, 4, 3, seed=1)[0]
    m = DiffuseInterreflection(bounces=2, albedo=0.8, sun=Sun((0.3, 0.2, 1.0), 1.5))
    r = Recipe(m, resolution=8, samples=12, seed=9, prepass_samples=5)
    pre = r.prepass()
    assert pre.model.bounces == 1 and pre.samples == 5 and pre.seed != r.seed
    prev = as_prepass(bake(f, pre.model, resolution=8, samples=5, seed=pre.seed,
                           estimator="path", progress=False).textures)
    acc = accel.build(f)
    want, _ = gather_chunk_textures(acc, m, 0, len(f), 8, 12, 9, prev)
    got = bake(f, m, resolution=8, samples=12, prepass_samples=5, seed=9,
               progress=False).textures
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("param, sun", [("latlong", None), ("equal-area", None),
                                        ("latlong", (0.3, -0.4, 0.87))])
def test_matches_brute_force_gather(param, sun):
    # The gather kernel against a NumPy gather (independent random numbers, brute-force
    # nearest hit and shadow rays, np.arccos/np.arctan2 texture coordinates) over the same
    # pre-pass, in a gas whose spheres overlap (buried points) and shadow each other.
    f = examples.gas(30, 0.25, seed=3, polydispersity=0.3)[0]
    res, samples, albedo = 8, 256, 0.9
    acc = accel.build(f)
    m = DiffuseInterreflection(bounces=1, albedo=albedo,
                               sun=None if sun is None else Sun(sun, irradiance=2.0))
    s_dir = None if sun is None else np.asarray(m.sun.direction)
    sun_term = 0.0 if sun is None else 2.0 / np.pi
    rng = np.random.default_rng(1)
    # A pre-pass with structure in it (so that a wrong texel or sphere would show).
    prev = as_prepass(rng.random((len(f), res, res)).astype(np.float32))
    ours, _ = gather_chunk_textures(acc, m, 0, len(f), res, samples, 4, prev, param)
    for p in (0, 7, 19):
        ref = gather_monte_carlo(f.positions, f.radii, p, prev, albedo, samples, rng, param,
                                 s_dir, sun_term)
        # The texels clear of buried points (the others are refitted; test_overlap_fit.py).
        clear = clear_texels(f.positions, f.radii, p, res, res, param)
        assert clear.sum() >= 8  # (the gas overlaps a lot: 16-30 of 64 texels are clear)
        diff = (ours[p] - ref)[clear]
        # Each sample is in [0, 1 + sun_term]: variance <= (1 + sun_term)^2 / 4, so
        # independent estimates of the same texel mean differ by noise of
        # sd <= (1 + sun_term) sqrt(2 / (4 S)).
        sd = (1 + sun_term) * np.sqrt(2 * 0.25 / samples)
        assert abs(diff.mean()) < 4 * sd / np.sqrt(diff.size)
        assert np.abs(diff).max() < 5 * sd
    if sun is not None:  # the sun is there and shadowed: not a vacuous comparison
        assert ours.max() > 1.2
        sunny = ours[:, :2].mean(axis=(1, 2))  # the rows facing the (high) sun
        assert sunny.min() < 0.8 * sunny.max()


def test_converges_to_the_path_tracer():
    # Against a 2048-sample path-traced reference: the gather's error falls like
    # 1/sqrt(samples) (pre-pass and final pass scaled together) until the small bias of
    # interpolating the pre-pass, and beats the path tracer at the same final sample count.
    f = examples.cracked_block(4, 4, 3, seed=2)
    m = DiffuseInterreflection(bounces=3, albedo=0.8)
    ref = bake(f, m, resolution=8, samples=2048, seed=99, estimator="path",
               progress=False).textures

    def err(**kw):
        return np.mean([np.sqrt(np.mean((bake(f, m, resolution=8, seed=s, progress=False,
                                              **kw).textures - ref) ** 2)) for s in (1, 2)])

    ss = [(1, 4), (4, 16), (16, 64)]
    e = [err(prepass_samples=a, samples=b) for a, b in ss]
    slope = np.polyfit(np.log([b for _, b in ss]), np.log(e), 1)[0]
    assert slope < -0.5, (slope, e)
    assert e[-1] < err(samples=64, estimator="path"), e
    assert err(prepass_samples=64, samples=256) < 0.025  # the interpolation bias is small


@pytest.mark.parametrize("estimator", ["gather", "path"])
def test_white_furnace_both_estimators(estimator):
    # Albedo 1: every sample adds 1 (escape) or the lookup of a pre-pass that is itself <= 1.
    f = examples.cube4()
    means = []
    for b in (0, 1, 3, 8):
        t = bake(f, DiffuseInterreflection(bounces=b, albedo=1.0), resolution=8, samples=32,
                 estimator=estimator, progress=False).textures
        assert t.max() <= 1.0
        means.append(float(t.mean()))
    assert means[0] < means[1] < means[2] < means[3] and means[3] > 0.7, means


@pytest.mark.parametrize("estimator", ["gather", "path"])
def test_isolated_sphere_and_sun(estimator):
    m = DiffuseInterreflection(bounces=2, sun=Sun((0.0, 0.0, 1.0), irradiance=np.pi))
    t = bake(Frame([[0, 0, 0]], 1.0), m, resolution=8, samples=16, estimator=estimator,
             progress=False).textures
    assert t.min() >= 1.0 - 1e-6 and t[:, 4:].max() <= 1.0 + 1e-6  # lower half: sky alone
    assert t[0, 0].mean() > 1.9  # the top row faces the sun: ~1 + cos(small angle)


def _prepass_done(store_path) -> np.ndarray | None:
    d = store_path / "frames" / "00000" / "plts" / "prepass"
    if not (d / "zarr.json").exists():
        return None
    return np.asarray(zarr.open_group(d, mode="r")["done"][...])


class _Stop(Exception):
    pass


@pytest.mark.parametrize("phase", ["pre-pass", "final"])
def test_interrupted_in_either_pass_resumes_bit_for_bit(tmp_path, monkeypatch, capsys, phase):
    from luxel.cli import main
    from luxel.store._bake import BakeWriter

    f = examples.cracked_block(6, 5, 4, seed=4)
    m = DiffuseInterreflection(bounces=2, albedo=0.8)
    kw = dict(resolution=8, samples=6, prepass_samples=3, chunk_size=32, progress=False)
    ref = tmp_path / "ref.zarr"
    create(ref, f)
    bake_to_store(ref, m, **{**kw, "chunk_size": 100})
    want = open_store(ref).plts(0).textures
    assert _prepass_done(ref) is None  # deleted when the bake finished

    out = tmp_path / "out.zarr"
    create(out, f)
    name = "write_prepass_chunk" if phase == "pre-pass" else "write_chunk"
    orig = getattr(BakeWriter, name)
    calls = []

    def flaky(self, k, tex):
        if len(calls) == 2:
            raise _Stop  # as a Ctrl-C between two chunks
        calls.append(k)
        orig(self, k, tex)

    monkeypatch.setattr(BakeWriter, name, flaky)
    with pytest.raises(_Stop):
        bake_to_store(out, m, **kw)
    monkeypatch.setattr(BakeWriter, name, orig)
    done = _prepass_done(out)
    st = open_store(out)
    if phase == "pre-pass":
        assert done.sum() == 2 and st.plt_status(0)["chunks_done"] == 0
    else:
        assert done.all() and st.plt_status(0)["chunks_done"] == 2
    capsys.readouterr()
    assert main(["info", str(out)]) == 0
    n_chunks = st.plt_status(0)["n_chunks"]
    line = capsys.readouterr().out
    assert "gather, 3 + 6 samples" in line
    assert f"(pre-pass: {int(done.sum())} of {n_chunks} chunks)" in line
    with pytest.raises(StoreError, match="incomplete"):
        st.plts(0)
    res = bake_to_store(out, m, **kw)
    assert res["chunks_skipped"] == (0 if phase == "pre-pass" else 2)
    baked = open_store(out).plts(0)
    got, params = baked.textures, baked.params
    np.testing.assert_array_equal(got, want)
    assert params["estimator"] == "gather" and _prepass_done(out) is None


def test_path_traced_store_is_not_resumed_as_a_gather(tmp_path):
    f = examples.cracked_block(4, 4, 3, seed=0)
    m = DiffuseInterreflection(bounces=2)
    out = tmp_path / "out.zarr"
    create(out, f)
    kw = dict(resolution=4, samples=4, chunk_size=16, progress=False)
    bake_to_store(out, m, estimator="path", **kw)
    full = open_store(out).plts(0).textures
    # A store from before the estimator was recorded: its DI params lack the key.
    g = zarr.open_group(out / "frames" / "00000" / "plts", mode="r+")
    params = dict(g.attrs["params"])
    del params["estimator"]
    g.attrs["params"] = params
    g["done"][1] = False  # and it was interrupted
    with pytest.raises(StoreError, match="estimator.*pass force=True"):
        bake_to_store(out, m, **kw)
    # Named explicitly, the old store resumes: the same parameters in its spelling.
    res = bake_to_store(out, m, estimator="path", **kw)
    assert res["chunks_baked"] == 1 and res["chunks_skipped"] == 2
    after = open_store(out).plts(0).textures
    np.testing.assert_array_equal(after, full)


def test_cli_estimator_options(tmp_path, capsys):
    from luxel.cli import main

    f = examples.cracked_block(4, 4, 3, seed=0)[0]
    inp = tmp_path / "in.npz"
    np.savez(inp, positions=f.positions, radii=f.radii)
    out = tmp_path / "out.zarr"
    with pytest.raises(SystemExit) as exc:
        main(["bake", str(inp), "-o", str(out), "--model", "ao", "--estimator", "path", "-q"])
    assert exc.value.code == 2
    assert "--model di" in capsys.readouterr().err
    assert not out.exists()  # refused before anything was written
    assert main(["bake", str(inp), "-o", str(out), "--model", "di", "--bounces", "1",
                 "--res", "4", "--samples", "4", "--prepass-samples", "2", "-q"]) == 0
    params = open_store(out).plts(0).params
    assert (params["estimator"], params["samples"], params["prepass_samples"]) == ("gather", 4, 2)
    assert main(["bake", str(inp), "-o", str(out), "--model", "di", "--bounces", "1",
                 "--res", "4", "--samples", "4", "--estimator", "path", "-q"]) != 0
    assert "use --force" in capsys.readouterr().err


@pytest.mark.parametrize("started", [dict(model=AmbientOcclusion(), samples=24),
                                     dict(model=DiffuseInterreflection(1), estimator="path")])
def test_rerun_with_defaults_continues_with_the_bakes_own_sampling(tmp_path, started, capsys):
    # A bake started with other sample counts (e.g. an older luxel's defaults) and
    # interrupted: the same command with the defaults continues it, bit for bit.
    f = examples.cracked_block(4, 4, 3, seed=0)
    model = started["model"]
    kw = dict(resolution=4, chunk_size=16)
    ref = tmp_path / "ref.zarr"
    create(ref, f)
    bake_to_store(ref, progress=False, **started, **kw)
    baked = open_store(ref).plts(0)
    want, want_params = baked.textures, baked.params
    out = tmp_path / "out.zarr"
    create(out, f)
    bake_to_store(out, progress=False, **started, **kw)
    zarr.open_group(out / "frames" / "00000" / "plts", mode="r+")["done"][1] = False
    res = bake_to_store(out, model, progress=True, **kw)  # defaults: samples=None, ...
    assert res["chunks_baked"] == 1
    assert "continuing with those" in capsys.readouterr().err
    baked = open_store(out).plts(0)
    got, params = baked.textures, baked.params
    np.testing.assert_array_equal(got, want)
    assert params["samples"] == want_params["samples"]
    # An explicit, different count is still refused.
    with pytest.raises(StoreError, match="pass force=True"):
        bake_to_store(out, model, samples=5, progress=False, **kw)
