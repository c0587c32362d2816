"""Coincident particles (duplicated atoms are common in real files): a point on one sphere
lies on the other's surface, and rounding must not decide at random that it is buried."""

import numpy as np
import pytest

import luxel
from luxel.scene import Frame, examples


@pytest.mark.parametrize("model", [luxel.AmbientOcclusion(),
                                   luxel.DiffuseInterreflection(bounces=2)])
def test_coincident_isolated_spheres_are_lit(model):
    # Three copies of one sphere (a centre not exactly representable, so the surface points
    # round differently): each is an isolated sphere under the sky, T = 1 everywhere.
    c = np.array([[0.1, 0.7, -0.3]] * 3, np.float32)
    f = Frame(c, np.full(3, 0.5, np.float32))
    t = luxel.bake(f, model, resolution=8, samples=16, progress=False).textures
    np.testing.assert_array_equal(t, np.ones_like(t))


@pytest.mark.parametrize("model", [luxel.AmbientOcclusion(),
                                   luxel.DiffuseInterreflection(bounces=2)])
def test_duplicates_do_not_change_the_block(model):
    f = examples.cracked_block(8, 8, 6, seed=1)[0]
    n = len(f)
    dup = np.arange(0, n, 3)
    g = Frame(np.concatenate([f.positions, f.positions[dup]]),
              np.concatenate([f.radii, f.radii[dup]]))
    a = luxel.bake(f, model, resolution=8, samples=16, progress=False).textures
    b = luxel.bake(g, model, resolution=8, samples=16, progress=False).textures
    # The originals keep their keys: their textures are the same estimate.
    np.testing.assert_allclose(b[:n], a, atol=1e-6)
    # A duplicate is another estimate of the same texture (other random numbers): no
    # black copies, the same mean.
    err = b[n:] - a[dup]
    assert abs(err.mean()) < 0.01
    assert np.sqrt((err ** 2).mean()) < 0.15
    lit = a[dup].reshape(len(dup), -1).max(axis=1) > 0
    assert (b[n:].reshape(len(dup), -1)[lit].max(axis=1) > 0).all()


def test_duplicates_render_like_the_original():
    f = examples.cube4_inserted(2, seed=0)[0]
    n = len(f)
    g = Frame(np.concatenate([f.positions, f.positions]), np.concatenate([f.radii, f.radii]))
    cam = luxel.Camera.fit(f, width=64, height=48)
    for vis in ("raster", "raycast"):
        a = luxel.render(f, cam, "phong-shadows", colors=(0.8, 0.7, 0.6), visibility=vis)
        b = luxel.render(g, cam, "phong-shadows", colors=(0.8, 0.7, 0.6), visibility=vis)
        np.testing.assert_allclose(a, b, atol=1e-6)
