"""The ray caster against the brute-force renderer of tests/naive.py, and its options."""

import numpy as np
import pytest

import luxel
from luxel.errors import RenderError
from luxel.rendering import Phong
from luxel.rendering.colors import srgb_to_linear
from luxel.scene import Frame, examples
from tests.naive import render_phong


def _compare(scene, cam, shading, threads):
    ph = Phong()
    f = scene[0]
    cols = np.random.default_rng(0).uniform(0.2, 1.0, (len(f), 3)).astype(np.float32)
    img, hits = luxel.render(scene, cam, shading, colors=cols, threads=threads, return_hits=True)
    ref, rhits = render_phong(cam, f.positions.astype(np.float64), f.radii.astype(np.float64),
                              cols.astype(np.float64), ph.world_light(cam), ph.ambient,
                              ph.diffuse, ph.specular, ph.shininess, shading == "phong-shadows")
    same = hits == rhits
    # Only silhouette pixels (a ray grazing two spheres) may pick a different sphere.
    assert same.mean() > 0.998
    err = np.abs(img - ref)[same]
    assert err.max() < 2e-4
    # Shadows and light: the image is not trivially flat.
    return img, hits


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("shading", ["phong", "phong-shadows"])
def test_matches_brute_force_cube(shading, threads):
    scene = examples.cube4_inserted(3, seed=1)
    cam = luxel.Camera.fit(scene, direction=(-1, 1.2, -0.8), width=96, height=72)
    img, hits = _compare(scene, cam, shading, threads)
    assert 0.2 < (hits >= 0).mean() < 0.8


@pytest.mark.parametrize("shading", ["phong", "phong-shadows"])
def test_matches_brute_force_gas(shading):
    scene = examples.gas(300, 0.15, seed=5, polydispersity=0.4)
    cam = luxel.Camera.fit(scene, direction=(0.3, 1.0, -0.5), width=80, height=80)
    _compare(scene, cam, shading, 2)


def test_shadows_darken_and_only_darken():
    scene = examples.cracked_block(10, 10, 6)
    cam = luxel.Camera.fit(scene, width=120, height=90)
    a = luxel.render(scene, cam, "phong")
    b = luxel.render(scene, cam, "phong-shadows")
    assert np.all(b <= a + 1e-7)
    assert (b < a - 1e-3).mean() > 0.01


def test_single_sphere_shading_is_analytic():
    # Sphere at the origin seen head-on along -y; the light comes from the eye (headlight).
    cam = luxel.Camera(eye=(0, -10, 0), target=(0, 0, 0), fov_y=20, width=101, height=101)
    ph = Phong(ambient=0.1, diffuse=0.9, specular=0.0, light=(0, 0, 1))
    img = luxel.render(Frame([[0, 0, 0]], 1.0), cam, "phong", colors=(1, 1, 1), phong=ph)
    # The centre pixel sees the point whose normal faces the eye: 0.1 + 0.9 * 1.
    assert img[50, 50, 0] == pytest.approx(1.0, abs=2e-3)
    assert np.allclose(img[0, 0], 1.0)  # background


def test_supersampling_converges_to_mean():
    scene = examples.cube4()
    cam = luxel.Camera.fit(scene, width=40, height=30)
    big = luxel.render(scene, cam.replace(width=160, height=120), "phong")
    ss = luxel.render(scene, cam, "phong", supersample=4)
    box = big.reshape(30, 4, 40, 4, 3).mean(axis=(1, 3))
    np.testing.assert_allclose(ss, box, atol=1e-5)


def test_threads_do_not_change_the_image():
    scene = examples.cracked_block(12, 12, 8)
    cam = luxel.Camera.fit(scene, width=64, height=48)
    a = luxel.render(scene, cam, "phong-shadows", threads=1)
    b = luxel.render(scene, cam, "phong-shadows", threads=2)
    np.testing.assert_array_equal(a, b)


def test_colors_modes():
    scene = examples.gas(200, 0.1, seed=1)
    f = scene[0]
    cam = luxel.Camera.fit(scene, width=48, height=48)
    ph = Phong(ambient=1.0, diffuse=0.0, specular=0.0)  # unlit: pixels show the colour itself
    img, hits = luxel.render(scene, cam, "phong", colors="speed", cmap="viridis", phong=ph,
                             return_hits=True)
    import matplotlib

    v = f.attributes["speed"]
    x = (v - v.min()) / (v.max() - v.min())
    expect = srgb_to_linear(matplotlib.colormaps["viridis"](x)[:, :3])
    m = hits >= 0
    np.testing.assert_allclose(img[m], expect[hits[m]], atol=1e-5)
    img, hits = luxel.render(scene, cam, "phong", colors="type", phong=ph, return_hits=True)
    m = hits >= 0
    t = f.types[hits[m]]
    assert len({tuple(c) for c in np.round(img[m], 5)}) == 2
    assert np.allclose(img[m][t == 0], img[m][t == 0][0])
    one = luxel.render(scene, cam, "phong", colors=(0.2, 0.4, 0.6), phong=ph)
    assert np.allclose(one[m], [0.2, 0.4, 0.6])


@pytest.mark.parametrize("bad, match", [
    (dict(shading="gouraud"), "unknown shading"),
    (dict(colors="nope"), "no attribute"),
    (dict(colors=np.ones((3, 3))), "colours must be"),
    (dict(colors="speed", cmap="not-a-map"), "unknown colormap"),
    (dict(supersample=0), "supersample"),
])
def test_bad_options_raise(bad, match):
    scene = examples.gas(50, 0.1)
    with pytest.raises(RenderError, match=match):
        luxel.render(scene, luxel.Camera.fit(scene, width=8, height=8), **bad)


def test_camera_inside_particle_raises():
    cam = luxel.Camera(eye=(0.1, 0, 0), target=(5, 0, 0), width=8, height=8)
    with pytest.raises(RenderError, match="inside particle 0"):
        luxel.render(Frame([[0, 0, 0]], 1.0), cam)
