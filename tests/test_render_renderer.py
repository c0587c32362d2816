"""The Renderer: same images as luxel.render, per-frame state built once, textures read once
and again when the store changes, the convenience's registry bounded."""

from __future__ import annotations

import numpy as np
import pytest

import luxel
from luxel import examples
from luxel import store as ls
from luxel.baking import bake_to_store
from luxel.compress import compress_store
from luxel.rendering import RECENT, Renderer, renderer, renderer_for


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    """A store of a small cracked block with AO textures and vq4."""
    p = tmp_path_factory.mktemp("baked") / "cb.zarr"
    st = ls.create(p, examples.cracked_block(8, 8, 6))
    bake_to_store(st, luxel.AmbientOcclusion(), 8, 4, 0, progress=False, chunk_size=128)
    compress_store(ls.open(p, "r+"), vq=4, progress=False)
    return p


def _cam(f, w=48, h=36):
    return luxel.Camera.fit(f, width=w, height=h)


@pytest.mark.parametrize("shading", ["phong", "phong-shadows", "plt", "reference-ao"])
def test_renderer_equals_render(baked, shading):
    st = luxel.open(baked)
    f = st.scene[0]
    kw = {"samples": 4} if shading.startswith("reference") else {}
    r = Renderer(st)
    for cam in _cam(f).orbit(3):
        want = luxel.render(st, cam, shading, supersample=2, **kw)
        np.testing.assert_array_equal(r.render(cam, shading, supersample=2, **kw), want)
    if shading == "plt":
        tex = st.plts(0).textures
        np.testing.assert_allclose(Renderer(f).render(cam, "plt", plts=tex),
                                   r.render(cam, "plt"), atol=2e-6)


def test_per_frame_state_is_built_once(baked, monkeypatch):
    builds, loads = [], []
    real_build, real_load = renderer._accel.build, renderer.load_plts
    monkeypatch.setattr(renderer._accel, "build", lambda *a, **k: builds.append(1) or real_build(*a, **k))
    monkeypatch.setattr(renderer, "load_plts", lambda *a, **k: loads.append(1) or real_load(*a, **k))
    st = luxel.open(baked)
    cams = _cam(st.scene[0]).orbit(4)
    for c in cams:
        luxel.render(luxel.open(baked), c, "plt")  # a store is known by its path
    # PLT shading after splatting traces no ray: the acceleration structure is never built.
    assert builds == [] and loads == [1]
    for c in cams:
        luxel.render(st, c, "plt", plts="vq")
        luxel.render(st, c, "phong-shadows")
    assert builds == [1] and loads == [1, 1]


def test_a_rebaked_store_is_read_again(baked, tmp_path):
    p = tmp_path / "re.zarr"
    st = ls.create(p, examples.cracked_block(6, 6, 4))
    bake_to_store(st, luxel.AmbientOcclusion(), 8, 4, 0, progress=False)
    st = luxel.open(p)
    cam = _cam(st.scene[0])
    a = luxel.render(st, cam, "plt").copy()
    np.testing.assert_array_equal(luxel.render(st, cam, "plt"), a)
    bake_to_store(ls.open(p, "r+"), luxel.AmbientOcclusion(), 8, 4, 7, force=True,
                  progress=False)
    b = luxel.render(st, cam, "plt")
    assert not np.array_equal(a, b)  # another seed: other textures, seen at once
    np.testing.assert_array_equal(b, luxel.render(luxel.open(p), cam, "plt"))


def test_arrays_are_converted_once_and_whole_changes_seen(baked, monkeypatch):
    calls = []
    real = renderer.plt_source
    monkeypatch.setattr(renderer, "plt_source", lambda *a, **k: calls.append(1) or real(*a, **k))
    st = luxel.open(baked)
    f = st.scene[0]
    tex = st.plts(0).textures.astype(np.float64)  # converted to float32 by the renderer
    cam = _cam(f)
    a = luxel.render(f, cam, "plt", plts=tex).copy()
    luxel.render(f, cam, "plt", plts=tex)
    assert len(calls) == 1
    tex *= 0.5  # in place: the fingerprint notices
    b = luxel.render(f, cam, "plt", plts=tex)
    assert len(calls) == 2
    fg = a != 1.0
    np.testing.assert_allclose(b[fg], a[fg] * 0.5, rtol=1e-6)


def test_the_registry_is_bounded():
    scene = examples.gas(50, seed=1)
    frames = [luxel.Frame(scene[0].positions + k, scene[0].radii) for k in range(RECENT + 3)]
    rs = [renderer_for(fr) for fr in frames]
    assert renderer_for(frames[-1]) is rs[-1]
    assert renderer_for(frames[0]) is not rs[0]  # dropped: only the RECENT last are kept
    from luxel.rendering import _RECENT

    assert len(_RECENT) <= RECENT


def test_textures_for_another_frame_are_refused(baked):
    st = luxel.open(baked)
    with pytest.raises(luxel.errors.RenderError, match="for 3 particles"):
        Renderer(st).render(_cam(st.scene[0]), "plt", plts=np.zeros((3, 8, 8), np.float32))


def test_a_store_made_again_at_the_same_path_is_another_store(tmp_path):
    import shutil

    p = tmp_path / "again.zarr"
    for k, dims in enumerate(((6, 6, 4), (5, 7, 4))):
        if p.exists():
            shutil.rmtree(p)
        st = ls.create(p, examples.cracked_block(*dims, seed=k))
        bake_to_store(st, luxel.AmbientOcclusion(), 4, 2, 0, progress=False)
        st = luxel.open(p)
        assert len(renderer_for(st).frame) == st.frame_n(0)
        img = luxel.render(st, _cam(st.scene[0]), "plt")
        np.testing.assert_array_equal(img, Renderer(st).render(_cam(st.scene[0]), "plt"))


def test_multi_frame_plts_render_their_frame():
    scene = luxel.Scene([examples.cube4()[0], luxel.Frame(examples.cube4()[0].positions * 1.01,
                                                          examples.cube4()[0].radii)])
    plts = luxel.bake(scene, luxel.AmbientOcclusion(), resolution=4, samples=2, frames=[1],
                      progress=False)
    cam = _cam(scene[1])
    img = luxel.render(scene, cam, "plt", frame=1, plts=plts)
    np.testing.assert_array_equal(img, Renderer(scene, 1).render(cam, "plt", plts=plts))
    one = luxel.bake(scene[1], luxel.AmbientOcclusion(), resolution=4, samples=2,
                     progress=False)  # baked from the frame itself: its frame 0
    np.testing.assert_array_equal(luxel.render(scene, cam, "plt", frame=1, plts=one), img)


def test_threads_render_one_renderer_at_once(baked):
    from concurrent.futures import ThreadPoolExecutor

    st = luxel.open(baked)
    r = Renderer(st)
    cams = _cam(st.scene[0]).orbit(6)
    want = [r.render(c, "plt", threads=1) for c in cams]
    with ThreadPoolExecutor(3) as ex:
        got = list(ex.map(lambda c: r.render(c, "plt", threads=1), cams))
    for a, b in zip(want, got):
        np.testing.assert_array_equal(a, b)
