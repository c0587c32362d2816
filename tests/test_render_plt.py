"""PLT shading (``render(..., "plt")``) against a brute-force NumPy renderer, its
representations against their own decode(), and its inputs and errors."""

import math

import numpy as np
import pytest

import luxel
from luxel import compress
from luxel.errors import RenderError
from luxel.rendering import load_plts, plt_source
from luxel.rendering._plt import atan2_fast, bilinear_taps, texcoord
from luxel.rendering.plt import KIND_PCA
from luxel.scene import Frame, examples
from tests.naive import render_plt


def _scene():
    return examples.cube4_inserted(3, seed=1)


def _textures(n, res=16, seed=0):
    # Smooth in phi and theta plus noise, so both interpolation and texel identity matter.
    rng = np.random.default_rng(seed)
    th = (np.arange(res) + 0.5) * np.pi / res
    ph = (np.arange(res) + 0.5) * 2 * np.pi / res
    base = 0.5 + 0.3 * np.cos(th)[:, None] * np.sin(ph)[None, :]
    return (base[None] * rng.uniform(0.5, 1.5, (n, 1, 1))
            + rng.uniform(0, 0.2, (n, res, res))).astype(np.float32)


def _colors(n, seed=1):
    return np.random.default_rng(seed).uniform(0.2, 1.0, (n, 3)).astype(np.float32)


@pytest.mark.parametrize("param", ["latlong", "equal-area"])
@pytest.mark.parametrize("threads", [1, 2])
def test_matches_brute_force(param, threads):
    scene = _scene()
    f = scene[0]
    cam = luxel.Camera.fit(scene, direction=(-1, 1.2, -0.8), width=96, height=72)
    tex = _textures(len(f))
    cols = _colors(len(f))
    src = plt_source(tex, parametrization=param)
    img, hits = luxel.render(scene, cam, "plt", colors=cols, plts=src, threads=threads,
                             return_hits=True)
    ref, rhits = render_plt(cam, f.positions.astype(np.float64), f.radii.astype(np.float64),
                            cols.astype(np.float64), tex, param)
    same = hits == rhits
    assert same.mean() > 0.998
    assert 0.2 < (hits >= 0).mean() < 0.8
    # The polynomial arctangent is good to 4e-8 rad: texture values agree to ~1e-6.
    assert np.abs(img - ref)[same].max() < 2e-5
    assert np.array_equal(img[hits < 0], np.ones(((hits < 0).sum(), 3), np.float32))


@pytest.mark.parametrize("threads", [1, 2])
def test_fused_splat_and_lookup_equal_the_two_passes(threads):
    """render() splats and shades each band in one kernel (splat_plt_raw / _pca), from the
    offsets the splat kept; the image is that of raster_visibility then plt_raw_kernel /
    plt_pca_kernel (same hits; offsets rounded to float32: T within 2e-6), for every
    representation kind, and the ray-cast visibility gives the same picture."""
    from luxel.rendering import _plt, renderer_for
    from luxel.rendering._raster import raster_visibility
    from luxel.rendering._rays import band_order

    scene = examples.cracked_block(9, 8, 7, seed=3)
    f = scene[0]
    cam = luxel.Camera.fit(scene, direction=(-1, 1.2, -0.8), width=90, height=70)
    tex = _textures(len(f))
    tex[::4] = 0.0
    cols = _colors(len(f))
    bg = np.array([0.2, 0.3, 0.4])
    for rep in (tex, compress.cull(tex), compress.vq(tex, ratio=4, codebook="uint8"),
                compress.pca(tex, k=5, coefficients="uint8")):
        src = plt_source(rep)
        img, hits = luxel.render(f, cam, "plt", colors=cols, plts=src, background=bg,
                                 threads=threads, return_hits=True)
        h2 = np.empty((70, 90), np.int32)
        d2 = np.empty((70, 90))
        ref = np.empty((70, 90, 3), np.float32)
        with luxel.config.threads(threads):
            raster_visibility(renderer_for(f).bricks, cam.raster(), h2, d2, threads)
            bands = band_order(70, threads)
            if src.kind == KIND_PCA:
                _plt.plt_pca_kernel(cam.raster(), h2, d2, f.positions, cols, bg, src.planes,
                                    src.coef, src.index, src.res, src.res, src.param, bands, 4,
                                    ref)
            else:
                _plt.plt_raw_kernel(cam.raster(), h2, d2, f.positions, cols, bg, src.tex,
                                    src.index, src.factor, src.res, src.res, src.param, bands,
                                    4, ref)
        assert np.array_equal(hits, h2)
        np.testing.assert_allclose(img, ref, atol=2e-6)
        assert np.array_equal(img[hits < 0], np.broadcast_to(bg.astype(np.float32),
                                                              ((hits < 0).sum(), 3)))
        assert 0.2 < (hits >= 0).mean() < 0.9
        rc = luxel.render(f, cam, "plt", colors=cols, plts=src, background=bg,
                          threads=threads, visibility="raycast")
        np.testing.assert_allclose(rc, img, atol=2e-6)
        # Supersampled: the fused kernel shades the large image, then the box filter.
        ss = luxel.render(f, cam, "plt", colors=cols, plts=src, background=bg,
                          threads=threads, supersample=2)
        ssr = luxel.render(f, cam, "plt", colors=cols, plts=src, background=bg,
                           threads=threads, supersample=2, visibility="raycast")
        np.testing.assert_allclose(ss, ssr, atol=2e-6)


def test_constant_textures_give_the_colour():
    scene = _scene()
    f = scene[0]
    cols = _colors(len(f))
    cam = luxel.Camera.fit(scene, width=64, height=48)
    img, hits = luxel.render(scene, cam, "plt", colors=cols, return_hits=True,
                             plts=np.full((len(f), 8, 8), 0.75, np.float32))
    fg = hits >= 0
    np.testing.assert_allclose(img[fg], 0.75 * cols[hits[fg]], rtol=1e-6)


def test_isolated_sphere_baked_ao_is_the_colour():
    # An isolated sphere under the sky has T = 1 everywhere (bake oracle), so the linear
    # image is exactly the particle colour on the whole disc.
    f = Frame(np.zeros((1, 3), np.float32), np.ones(1, np.float32))
    plts = luxel.bake(f, luxel.AmbientOcclusion(), resolution=8, samples=4, progress=False)
    cam = luxel.Camera(eye=(0, -6, 2), target=(0, 0, 0), width=48, height=48)
    img, hits = luxel.render(f, cam, "plt", colors=(0.3, 0.6, 0.9), plts=plts, return_hits=True)
    fg = hits >= 0
    assert fg.sum() > 300
    np.testing.assert_allclose(img[fg], np.broadcast_to([0.3, 0.6, 0.9], img[fg].shape),
                               rtol=1e-6)


def test_atan2_fast_accuracy():
    rng = np.random.default_rng(3)
    y, x = rng.normal(size=(2, 20000))
    pts = [(0.0, 1.0), (1.0, 0.0), (0.0, -1.0), (-1.0, 0.0), (1.0, 1.0), (-1.0, -1.0),
           (1e-300, -1.0), (-1e-300, -1.0), (0.0, 0.0)]
    got = np.array([atan2_fast(a, b) for a, b in zip(y, x)])
    assert np.abs(got - np.arctan2(y, x)).max() < 4e-8
    for a, b in pts:
        assert abs(atan2_fast(a, b) - math.atan2(a, b)) < 4e-8, (a, b)


@pytest.mark.parametrize("param, code", [("latlong", 0), ("equal-area", 1)])
def test_texel_centres_read_their_texel(param, code):
    # At the centre of texel (i, j) the bilinear lookup has all its weight on that texel.
    h = w = 16
    for i in range(h):
        z = (math.cos((i + 0.5) * math.pi / h) if code == 0 else 1 - 2 * (i + 0.5) / h)
        s = math.sqrt(1 - z * z)
        for j in range(w):
            phi = (j + 0.5) * 2 * math.pi / w
            row, col = texcoord(s * math.cos(phi), s * math.sin(phi), z, h, w, code)
            assert abs(row - (i + 0.5)) < 1e-6 and abs(col - (j + 0.5)) < 1e-6
            taps = bilinear_taps(s * math.cos(phi), s * math.sin(phi), z, h, w, code)
            weight = {}
            for o, wt in zip(taps[:4], taps[4:]):
                weight[o] = weight.get(o, 0.0) + wt
            assert abs(weight[i * w + j] - 1) < 1e-5


def test_wraps_in_phi_and_clamps_at_the_poles():
    h = w = 8
    # Just below phi = 0: halfway between the last and the first column.
    o00, o01, o10, o11, w00, w01, *_ = bilinear_taps(math.cos(-1e-9), math.sin(-1e-9), 0.0, h, w, 0)
    assert o00 % w == w - 1 and o01 % w == 0
    assert abs(w00 - w01) < 1e-6
    # The north pole: both rows clamp to row 0.
    o00, o01, o10, o11, *_ = bilinear_taps(0.0, 0.0, 1.0, h, w, 0)
    assert o00 // w == 0 and o10 // w == 0


def _compare_rep(scene, rep, tex, cols, cam):
    f = scene[0]
    img = luxel.render(scene, cam, "plt", colors=cols, plts=rep)
    ref = luxel.render(scene, cam, "plt", colors=cols, plts=rep.decode())
    np.testing.assert_allclose(img, ref, atol=2e-6)
    return img


def test_representations_render_as_their_decode():
    scene = _scene()
    f = scene[0]
    tex = _textures(len(f))
    tex[::5] = 0.0  # black textures, culled
    cols = _colors(len(f))
    cam = luxel.Camera.fit(scene, width=64, height=48)
    c = compress.cull(tex)
    assert c.fraction_removed > 0.15
    _compare_rep(scene, c, tex, cols, cam)
    for cb in ("float32", "uint8"):
        _compare_rep(scene, compress.vq(tex, ratio=4, codebook=cb), tex, cols, cam)
    for co in ("float16", "uint8"):
        _compare_rep(scene, compress.pca(tex, k=6, coefficients=co), tex, cols, cam)


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    from luxel import store as lstore
    from luxel.baking import bake_to_store

    path = tmp_path_factory.mktemp("plt") / "s.zarr"
    lstore.create(path, examples.cracked_block(8, 8, 6, seed=2))
    bake_to_store(path, luxel.AmbientOcclusion(), samples=4, resolution=8, progress=False)
    compress.compress_store(path, pca=4, vq=4, progress=False)
    return path


def test_store_representations(store):
    st = luxel.open(store)
    f = st.scene[0]
    cam = luxel.Camera.fit(f, width=64, height=48)
    tex = st.plts(0).textures
    raw = luxel.render(st, cam, "plt")
    # Raw store textures stay uint8 codes; the image equals rendering the decoded floats.
    np.testing.assert_allclose(raw, luxel.render(f, cam, "plt", plts=tex), atol=2e-6)
    assert load_plts(st, 0).tex.dtype == np.uint8
    for name in ("vq", "pca", "cull", *st.reps(0)):
        img = luxel.render(st, cam, "plt", plts=name)
        assert img.shape == (48, 64, 3) and np.isfinite(img).all()
    vq = luxel.render(st, cam, "plt", plts="vq")
    assert 0 < np.abs(vq - raw).max() < 0.5


def test_errors(store, tmp_path):
    st = luxel.open(store)
    f = st.scene[0]
    cam = luxel.Camera.fit(f, width=32, height=24)
    with pytest.raises(RenderError, match="no representation 'vq9'"):
        luxel.render(st, cam, "plt", plts="vq9")
    with pytest.raises(RenderError, match="needs textures"):
        luxel.render(f, cam, "plt")
    with pytest.raises(RenderError, match="names a representation"):
        luxel.render(f, cam, "plt", plts="vq4")
    with pytest.raises(RenderError, match="are for 3 particles"):
        luxel.render(f, cam, "plt", plts=np.ones((3, 8, 8), np.float32))
    with pytest.raises(RenderError, match="NaN"):
        luxel.render(f, cam, "plt", plts=np.full((len(f), 8, 8), np.nan, np.float32))
    with pytest.raises(RenderError, match="res x res"):
        luxel.render(f, cam, "plt", plts=np.ones((len(f), 8, 4), np.float32))
    # A store without PLTs.
    from luxel import store as lstore

    bare = lstore.create(tmp_path / "bare.zarr", examples.cube4())
    with pytest.raises(RenderError, match="no PLTs"):
        luxel.render(bare, None, "plt")
