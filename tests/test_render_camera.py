"""Camera conventions (DESIGN.md): z up, pixel (0, 0) top-left, fov_y vertical, fit, orbit."""

import math

import numpy as np
import pytest

import luxel
from luxel.errors import CameraError
from luxel.scene import Frame, examples


def test_pixel_zero_is_top_left():
    cam = luxel.Camera(eye=(0, -10, 0), target=(0, 0, 0), up=(0, 0, 1), fov_y=40, width=40, height=30)
    o, d = cam.rays()
    # Top-left ray points up (+z) and left (-x when looking along +y with z up).
    assert d[0, 0, 2] > 0 and d[0, 0, 0] < 0
    assert d[-1, -1, 2] < 0 and d[-1, -1, 0] > 0
    # The top pixel centre lies half a pixel below the top edge of the fov_y / 2 frustum.
    top = math.degrees(math.atan2(d[0, 20, 2], d[0, 20, 1]))
    assert top == pytest.approx(math.degrees(math.atan(math.tan(math.radians(20)) * (1 - 1 / 30))), abs=1e-6)


def test_project_inverts_rays():
    cam = luxel.Camera(eye=(3, -7, 4), target=(0.5, 0, 0), fov_y=35, width=64, height=48)
    o, d = cam.rays()
    pts = o[10, 20] + 5 * d[10, 20]
    x, y, z = cam.project(pts)[0]
    assert (x, y) == pytest.approx((20.5, 10.5), abs=1e-9)


def test_fit_frames_every_sphere():
    f = examples.gas(400, 0.05, seed=3)[0]
    for direction in [(-1, 1.3, -0.9), (0, 0, -1), (1, 0, 0)]:
        cam = luxel.Camera.fit(f, direction=direction, width=320, height=200)
        fwd, right, up = cam.basis()
        # Project the silhouette extremes of every sphere: all inside the image.
        for axis in (right, up):
            for s in (1, -1):
                p = cam.project(f.positions + s * axis * f.radii[:, None])
                assert p[:, 0].min() >= 0 and p[:, 0].max() <= 320
                assert p[:, 1].min() >= 0 and p[:, 1].max() <= 200
        assert np.allclose(fwd, np.asarray(direction) / np.linalg.norm(direction))


def test_orbit_keeps_distance_and_target():
    cam = luxel.Camera.fit(examples.cube4(), width=64, height=64)
    cams = cam.orbit(8)
    dist = [np.linalg.norm(np.subtract(c.eye, c.target)) for c in cams]
    assert np.allclose(dist, dist[0])
    assert cams[0] == cam
    assert np.allclose(cams[4].eye[:2] - np.array(cam.target[:2]), -(np.array(cam.eye[:2]) - cam.target[:2]))


@pytest.mark.parametrize("kwargs", [
    dict(eye=(0, 0, 0), target=(0, 0, 0)),
    dict(eye=(0, 0, 5), target=(0, 0, 0), up=(0, 0, 1)),
    dict(eye=(0, 0, 5), target=(0, 0, 0), up=(0, 1, 0), fov_y=180),
    dict(eye=(0, 0, 5), target=(0, 0, 0), up=(0, 1, 0), width=0),
    dict(eye=(0, np.nan, 5), target=(0, 0, 0), up=(0, 1, 0)),
])
def test_degenerate_cameras_raise(kwargs):
    with pytest.raises(CameraError):
        luxel.Camera(**kwargs)


def test_fit_looking_straight_down_picks_another_up():
    cam = luxel.Camera.fit(Frame([[0, 0, 0]], 1.0), direction=(0, 0, -1))
    assert cam.eye[2] > 0
