"""Sequences: keyframed camera paths, background prefetch, the atomic movie writer, camera
checks."""

import json
import threading
import time

import imageio.v3 as iio
import numpy as np
import pytest

from luxel.errors import CameraError, ReadError
from luxel.rendering import Camera
from luxel.rendering.camera_path import CameraPath, Keyframe, load_camera_path
from luxel.rendering.series import MovieWriter, eye_inside, particles_in_view, prefetch
from luxel.scene import examples


def _write(tmp_path, data, name="path.json"):
    p = tmp_path / name
    p.write_text(json.dumps(data) if not isinstance(data, str) else data)
    return p


KEYS = [
    {"frame": 0, "eye": [10, 0, 2], "target": [0, 0, 0], "up": [0, 0, 1], "fov": 30},
    {"frame": 4, "eye": [0, 10, 5], "fov": 20},
    {"frame": 10, "eye": [-10, 0, 2], "target": [1, 1, 0]},
    {"frame": 13.5, "eye": [0, -10, 8], "up": [0, 1, 1]},
]


@pytest.mark.parametrize("interp", ["smooth", "linear"])
def test_path_passes_through_keyframes(tmp_path, interp):
    path = load_camera_path(_write(tmp_path, {"interpolation": interp, "keyframes": KEYS}))
    assert path.interpolation == interp and path.n_frames == 14
    want = [  # eye, target, up, fov after inheritance
        ((10, 0, 2), (0, 0, 0), (0, 0, 1), 30),
        ((0, 10, 5), (0, 0, 0), (0, 0, 1), 20),
        ((-10, 0, 2), (1, 1, 0), (0, 0, 1), 20),
        ((0, -10, 8), (1, 1, 0), (0, 1, 1), 20),
    ]
    rows = path.at([k["frame"] for k in KEYS])
    for row, (eye, tgt, up, fov) in zip(rows, want):
        np.testing.assert_allclose(row, [*eye, *tgt, *up, fov], atol=1e-12)
    cams = path.cameras([0, 4, 10], 32, 24)
    assert cams[1].eye == (0.0, 10.0, 5.0) and cams[1].fov_y == 20.0
    assert cams[0].width == 32 and cams[0].height == 24
    # before the first and after the last keyframe the camera holds still
    np.testing.assert_allclose(path.at([-3.0, 20.0]), rows[[0, -1]], atol=1e-12)


def test_linear_midpoints_and_smooth_reproduces_straight_lines(tmp_path):
    keys = [{"frame": 0, "eye": [0, 0, 10], "target": [0, 50, 0]}, {"frame": 2, "eye": [4, 0, 10]},
            {"frame": 6, "eye": [12, 0, 10]}]
    lin = load_camera_path(_write(tmp_path, {"interpolation": "linear", "keyframes": keys}))
    np.testing.assert_allclose(lin.at(1.0)[0, :3], [2, 0, 10])
    np.testing.assert_allclose(lin.at(4.0)[0, :3], [8, 0, 10])
    # Catmull-Rom with non-uniform knots is exact for motion at constant velocity.
    sm = load_camera_path(_write(tmp_path, keys))
    t = np.linspace(0, 6, 25)
    np.testing.assert_allclose(sm.at(t)[:, 0], 2 * t, atol=1e-12)


def test_smooth_path_has_continuous_velocity(tmp_path):
    path = load_camera_path(_write(tmp_path, {"keyframes": KEYS}))
    lin = CameraPath(path.keyframes, "linear")
    for k in (4.0, 10.0):
        e = 1e-6
        left = (path.at(k)[0] - path.at(k - e)[0]) / e
        right = (path.at(k + e)[0] - path.at(k)[0]) / e
        np.testing.assert_allclose(left, right, rtol=1e-4, atol=1e-4)
        ll = (lin.at(k)[0] - lin.at(k - e)[0]) / e
        lr = (lin.at(k + e)[0] - lin.at(k)[0]) / e
        assert np.abs(ll - lr).max() > 0.1  # the linear path has a kink there


def test_time_keys_use_fps_and_bare_lists(tmp_path):
    keys = [{"t": 0, "eye": [5, 0, 0]}, {"t": 1.5, "eye": [0, 5, 0]}]
    p = _write(tmp_path, {"fps": 10, "keyframes": keys})
    assert load_camera_path(p).keyframes[1].frame == 15
    assert load_camera_path(p, fps=24).keyframes[1].frame == 36  # the command's --fps wins
    bare = load_camera_path(_write(tmp_path, keys, "bare.json"), target=(1, 2, 3), fov=40)
    assert bare.keyframes[1].frame == 45 and bare.n_frames == 46  # default 30 fps
    assert bare.keyframes[0].target == (1, 2, 3) and bare.keyframes[1].fov == 40


def test_single_keyframe_is_a_fixed_camera(tmp_path):
    p = load_camera_path(_write(tmp_path, [{"frame": 3, "eye": [5, 0, 0]}]))
    assert p.n_frames == 4
    assert len({c for c in p.cameras(range(4), 8, 8)}) == 1


@pytest.mark.parametrize("data, msg", [
    ("{not json", "not valid JSON"),
    ({"frames": []}, "expected a list of keyframes"),
    ({"keyframes": [], "speed": 2}, "unknown key(s) speed"),
    ([], "no keyframes"),
    ([{"eye": [1, 0, 0]}], "keyframe 0: needs exactly one of"),
    ([{"frame": 0, "t": 0, "eye": [1, 0, 0]}], "keyframe 0: needs exactly one of"),
    ([{"frame": 0}], "keyframe 0: needs \"eye\""),
    ([{"frame": 0, "eye": [1, 0]}], "keyframe 0: eye must be 3 finite numbers"),
    ([{"frame": 0, "eye": [1, 0, 0]}, {"frame": 0, "eye": [2, 0, 0]}], "keyframe 1: frame 0 is not after"),
    ([{"frame": 0, "eye": [0, 0, 0]}], "keyframe 0: eye and target coincide"),
    ([{"frame": 0, "eye": [0, 0, 5], "up": [0, 0, 1]}], "keyframe 0: up (0.0, 0.0, 1.0) is parallel"),
    ([{"frame": 0, "eye": [1, 0, 0], "fov": 200}], "keyframe 0: fov must be in (0, 180)"),
    ([{"frame": 0, "eye": [1, 0, 0], "zoom": 2}], "keyframe 0: unknown key(s) zoom"),
    ({"interpolation": "cubic", "keyframes": [{"frame": 0, "eye": [1, 0, 0]}]}, "interpolation"),
])
def test_bad_files_name_file_and_keyframe(tmp_path, data, msg):
    p = _write(tmp_path, data)
    with pytest.raises(ReadError) as e:
        load_camera_path(p)
    assert str(p) in str(e.value) and msg in str(e.value)


def test_path_errors_from_interpolation():
    keys = (Keyframe(0, (1, 0, 0), (0, 0, 0), (0, 0, 1)), Keyframe(2, (-1, 0, 0), (0, 0, 0), (0, 0, -1)))
    with pytest.raises(CameraError, match="camera path frame 1: the interpolated up vector is zero"):
        CameraPath(keys, "linear").cameras([0, 1, 2], 8, 8)
    with pytest.raises(CameraError, match="strictly increasing"):
        CameraPath(keys[::-1])


def test_prefetch_reuses_runs_and_loads_ahead_in_the_background():
    calls, threads = [], []
    gate = threading.Event()

    def load(k):
        calls.append(k)
        threads.append(threading.current_thread().name)
        if k == 1:
            gate.set()  # the loader reached frame 1 while the consumer holds frame 0
        return f"data{k}"

    got = []
    for k, v in prefetch([0, 0, 0, 1, 2, 2], load):
        if k == 0 and not got:
            assert gate.wait(10)
        got.append((k, v))
    assert got == [(0, "data0")] * 3 + [(1, "data1")] + [(2, "data2")] * 2
    assert calls == [0, 1, 2]
    assert set(threads) == {"luxel-prefetch"}
    # in the caller's thread
    calls.clear()
    assert [v for _, v in prefetch([3, 3, 4], load, background=False)] == ["data3"] * 2 + ["data4"]
    assert calls == [3, 4]


def test_prefetch_raises_at_the_failing_key():
    def load(k):
        if k == 2:
            raise ValueError("frame 2 is broken")
        return k

    seen = []
    with pytest.raises(ValueError, match="frame 2 is broken"):
        for k, v in prefetch([0, 1, 2, 3], load):
            seen.append(v)
            time.sleep(0.01)
    assert seen == [0, 1]


def _frames(n, h=48, w=64):
    yy, xx = np.mgrid[0:h, 0:w]
    return [np.stack([(xx * 4 + 20 * k) % 256, yy * 5 % 256, np.full_like(xx, 40 * k % 256)],
                     axis=2).astype(np.uint8) for k in range(n)]


def test_movie_has_every_frame(tmp_path):
    frames = _frames(7)
    out = tmp_path / "sub" / "m.mp4"
    with MovieWriter(out, fps=12) as mw:
        for f in frames:
            mw.write(f)
    assert out.exists() and mw.frames == 7
    back = iio.imread(out)
    assert back.shape == (7, 48, 64, 3)
    # H.264 at CRF 18 is lossy but close
    assert np.abs(back.astype(int) - np.array(frames, int)).mean() < 6
    meta = iio.immeta(out)
    assert meta["fps"] == pytest.approx(12)
    assert [p.name for p in (tmp_path / "sub").iterdir()] == ["m.mp4"]


def test_movie_odd_size_is_padded(tmp_path):
    frames = [f[:47, :63] for f in _frames(3)]
    out = tmp_path / "odd.mp4"
    with MovieWriter(out) as mw:
        for f in frames:
            mw.write(f)
    assert iio.imread(out).shape == (3, 48, 64, 3)


def test_failed_movie_leaves_no_file_and_keeps_an_older_one(tmp_path):
    out = tmp_path / "m.mp4"
    out.write_bytes(b"older movie")
    with pytest.raises(KeyboardInterrupt):
        with MovieWriter(out) as mw:
            for k, f in enumerate(_frames(5)):
                if k == 3:
                    raise KeyboardInterrupt
                mw.write(f)
    assert out.read_bytes() == b"older movie"
    assert [p.name for p in tmp_path.iterdir()] == ["m.mp4"]
    with pytest.raises(ValueError, match="movie frame 1 is 32x48, the first was 64x48"):
        with MovieWriter(tmp_path / "n.mp4") as mw:
            mw.write(_frames(1)[0])
            mw.write(_frames(1)[0][:, :32])
    assert not (tmp_path / "n.mp4").exists()
    with pytest.raises(ValueError, match="no frame was written"):
        with MovieWriter(tmp_path / "e.mp4"):
            pass
    assert [p.name for p in tmp_path.iterdir()] == ["m.mp4"]


def test_camera_checks():
    f = examples.cube4()[0]
    cam = Camera.fit(f, width=32, height=24)
    assert eye_inside(f, cam) == -1
    assert particles_in_view(f, cam) == len(f)
    away = cam.replace(target=tuple(2 * np.array(cam.eye) - np.array(cam.target)))
    assert particles_in_view(f, away) == 0
    inside = cam.replace(eye=tuple(f.positions[5].astype(float)))
    assert eye_inside(f, inside) == 5
    # a narrow view at one sphere sees only the spheres in its frustum
    p = f.positions.astype(float)
    narrow = Camera(tuple(p[0] + (0, 0, 50)), tuple(p[0]), (0, 1, 0), 1.0, 16, 16)
    n = particles_in_view(f, narrow)
    assert 1 <= n < len(f)
