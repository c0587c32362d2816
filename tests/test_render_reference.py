"""Reference shadings (per-pixel Monte Carlo with the bake's model) against analytic truth,
against the baked textures, and for determinism."""

import math

import numpy as np
import pytest

import luxel
from luxel.errors import RenderError
from luxel.rendering import reference_T
from luxel.rendering._rays import band_order
from luxel.rendering._raster import build_bricks, raster_visibility
from luxel.scene import Frame, examples


def _one():
    return Frame(np.zeros((1, 3), np.float32), np.ones(1, np.float32))


@pytest.mark.parametrize("shading", ["reference-ao", "reference-di"])
def test_isolated_sphere_is_its_colour(shading):
    f = _one()
    cam = luxel.Camera(eye=(0, -6, 2), target=(0, 0, 0), width=40, height=40)
    img, hits = luxel.render(f, cam, shading, colors=(0.3, 0.6, 0.9), samples=8,
                             return_hits=True)
    fg = hits >= 0
    assert fg.sum() > 200
    np.testing.assert_allclose(img[fg], np.broadcast_to([0.3, 0.6, 0.9], img[fg].shape), rtol=1e-6)
    assert np.allclose(img[~fg], 1.0)


def test_two_spheres_analytic_occlusion():
    # Sphere B (radius r at distance D from A's centre) occludes (r/d)^2 cos(beta) of the
    # cosine-weighted hemisphere at a point of A where B lies wholly above the tangent plane.
    r, D = 0.6, 3.0
    f = Frame(np.array([[0, 0, 0], [D, 0, 0]], np.float32), np.array([1.0, r], np.float32))
    cam = luxel.Camera(eye=(1.2, -7, 1.0), target=(0, 0, 0), fov_y=25, width=64, height=64)
    S = 512
    img, hits = luxel.render(f, cam, "reference-ao", colors=(1, 1, 1), samples=S,
                             return_hits=True, seed=3)
    o, d = cam.rays()
    _, hh = luxel.render(f, cam, "phong", return_hits=True)
    # Visible points of A and their analytic T.
    from tests.naive import ray_spheres

    idx, t = ray_spheres(o.reshape(-1, 3), d.reshape(-1, 3), f.positions, f.radii)
    p = o.reshape(-1, 3) + t[:, None] * d.reshape(-1, 3)
    on_a = idx == 0
    n = p[on_a]
    to_b = np.array([D, 0, 0]) - n
    dist = np.linalg.norm(to_b, axis=1)
    cosb = np.einsum("ij,ij->i", n, to_b) / dist
    above = cosb > r / dist + 1e-3  # B wholly above the horizon (sin of its half-angle = r/d)
    truth = 1 - (r / dist) ** 2 * cosb
    got = img.reshape(-1, 3)[on_a, 0]
    assert above.sum() > 150
    err = got[above] - truth[above]
    sigma = np.sqrt(truth[above] * (1 - truth[above]) / S)
    # Sobol'-stratified directions do better than independent ones: bound by the iid sigma.
    assert np.abs(err).max() < 5 * sigma.max() + 1e-9
    assert abs(err.mean()) < 3 * sigma.mean() / math.sqrt(above.sum()) + 2e-3


def _vis(f, cam, nt=2):
    hits = np.empty((cam.height, cam.width), np.int32)
    depth = np.empty((cam.height, cam.width))
    raster_visibility(build_bricks(f.positions, f.radii), cam.raster(), hits, depth, nt)
    return hits, depth


def test_passes_and_threads_do_not_change_the_result():
    f = examples.cracked_block(8, 8, 6, seed=1)[0]
    cam = luxel.Camera.fit(f, width=40, height=30)
    hits, depth = _vis(f, cam)
    acc = luxel.accel.build(f)
    model = luxel.DiffuseInterreflection(bounces=2)
    raster = cam.raster()
    with luxel.config.threads(1):
        a, na = reference_T(acc, raster, hits, depth, band_order(30, 1), 4, model, 12, seed=5)
    with luxel.config.threads(2):
        b, nb = reference_T(acc, raster, hits, depth, band_order(30, 2), 4, model, 12, seed=5,
                            pass_samples=5)
    assert na == nb == 12
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)
    c, _ = reference_T(acc, raster, hits, depth, band_order(30, 2), 4, model, 12, seed=6)
    assert np.abs(c - a).max() > 0


def test_time_budget_stops_early():
    # A budget far below one pass (any pass takes microseconds): the run stops after the
    # first pass whatever the machine's speed (1 ms was exceeded only by the third pass on a
    # fast, quiet machine).
    f = examples.cracked_block(8, 8, 6, seed=1)[0]
    cam = luxel.Camera.fit(f, width=32, height=24)
    hits, depth = _vis(f, cam)
    acc = luxel.accel.build(f)
    calls = []
    _, done = reference_T(acc, cam.raster(), hits, depth, band_order(24, 2), 4,
                          luxel.DiffuseInterreflection(), 4096, time_budget=1e-9,
                          pass_samples=2, progress=lambda d, t: calls.append((d, t)))
    assert done == 2 and calls == [(2, 4096)]


def test_white_furnace():
    # Albedo 1, sky only: T rises with the bounces towards 1 and never exceeds it (+ noise).
    f = examples.cracked_block(8, 8, 6, seed=2)[0]
    cam = luxel.Camera.fit(f, width=48, height=36)
    means = []
    for b in (0, 2, 8):
        img, hits = luxel.render(f, cam, "reference-di", colors=(1, 1, 1), samples=64,
                                 model=luxel.DiffuseInterreflection(bounces=b, albedo=1.0),
                                 return_hits=True)
        fg = hits >= 0
        assert img[fg].max() <= 1.0 + 1e-12
        means.append(img[fg, 0].mean())
    assert means[0] < means[1] < means[2] <= 1.0


@pytest.mark.parametrize("sun", [None, luxel.Sun((0.3, -0.4, 0.87), 2.0)])
def test_plt_converges_to_the_reference(sun):
    # A well-sampled bake rendered with plt against the per-pixel reference of the same
    # model: they differ by the texture's resolution (and the noise of both). Measured:
    # sky only, RMSE 0.022 and bias -0.011 at T ~ 0.83; with a sun, the sharp shadow edges
    # cannot be held by 16x16 texels (99th percentile 0.27) while the median stays 0.015.
    f = examples.cracked_block(8, 8, 6, seed=4)[0]
    model = luxel.DiffuseInterreflection(bounces=2, sun=sun)
    plts = luxel.bake(f, model, resolution=16, samples=256, progress=False)
    cam = luxel.Camera.fit(f, width=64, height=48)
    a, hits = luxel.render(f, cam, "plt", plts=plts, colors=(1, 1, 1), return_hits=True)
    b = luxel.render(f, cam, "reference-di", model=model, samples=256, colors=(1, 1, 1))
    fg = hits >= 0
    diff = a[fg, 0] - b[fg, 0]
    if sun is None:
        assert np.sqrt(np.mean(diff ** 2)) < 0.035
        assert abs(diff.mean()) < 0.02
    else:
        assert np.median(np.abs(diff)) < 0.03
        # The sun makes a difference the reference sees too.
        c = luxel.render(f, cam, "reference-di", model=luxel.DiffuseInterreflection(bounces=2),
                         samples=64, colors=(1, 1, 1))
        assert b[fg, 0].mean() > c[fg, 0].mean() + 0.1


def test_errors():
    f = _one()
    with pytest.raises(RenderError, match="needs a AmbientOcclusion"):
        luxel.render(f, None, "reference-ao", model=luxel.DiffuseInterreflection())
    with pytest.raises(RenderError, match="samples must be"):
        luxel.render(f, None, "reference-di", samples=0)
    with pytest.raises(RenderError, match="time_budget"):
        luxel.render(f, None, "reference-di", time_budget=-1)
