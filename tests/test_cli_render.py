"""`luxel render` on stores and files: PLT shading, orbits, keyframed paths, movies, --bench,
errors that write nothing, Ctrl-C."""

import importlib
import json
import shutil
import signal
import subprocess
import sys
import time

import imageio.v3 as iio
import numpy as np
import pytest
from PIL import Image

import luxel
import luxel.store as ls
from luxel.baking import AmbientOcclusion, bake_to_store
from luxel.cli import main
from luxel.compress import compress_store
from luxel.rendering import Camera
from luxel.rendering.image import to_srgb8
from luxel.scene import examples

# the module (the attribute luxel.render is the function)
lr = importlib.import_module("luxel.rendering")
VIEW = (-1.0, 1.3, -0.9)


def _run(args):
    try:
        return main([str(a) for a in args])
    except SystemExit as e:
        return e.code


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    """A store of the small cracked block with AO textures, cull, pca4 and vq4."""
    p = tmp_path_factory.mktemp("baked") / "cb.zarr"
    st = ls.create(p, examples.cracked_block(8, 8, 6))
    bake_to_store(st, AmbientOcclusion(), 8, 4, 0, progress=False, chunk_size=128)
    compress_store(ls.open(p, "r+"), pca=4, vq=4, progress=False)
    return p


@pytest.fixture(scope="module")
def xyz(tmp_path_factory):
    """Three frames of 40 spheres moving apart (so a camera fitted to each would differ)."""
    path = tmp_path_factory.mktemp("xyz") / "a.xyz"
    rng = np.random.default_rng(0)
    p0 = rng.uniform(-5, 5, (40, 3))
    with open(path, "w") as fh:
        for k in range(3):
            p = p0 * (1 + 0.3 * k)
            fh.write(f"40\nframe {k}\n")
            for i, q in enumerate(p):
                fh.write(f"{'C' if i % 2 else 'O'} {q[0]:.5f} {q[1]:.5f} {q[2]:.5f}\n")
    return path


def _cam(frame, w=48, h=32):
    return Camera.fit(frame, direction=VIEW, width=w, height=h)


def _files(d):
    return sorted(p.name for p in d.iterdir()) if d.exists() else []


@pytest.mark.parametrize("rep, name", [(None, "raw"), ("vq", "vq4"), ("pca", "pca4"),
                                       ("cull", "cull"), ("pca4", "pca4")])
def test_plt_from_store_equals_the_api(baked, tmp_path, rep, name):
    npy = tmp_path / "p.npy"
    args = ["render", baked, "--shading", "plt", "--size", "48x32", "--aa", "1", "-o",
            tmp_path / "p.png", "--npy", npy, "-q"] + (["--plt", rep] if rep else [])
    assert _run(args) == 0
    st = ls.open(baked)
    want = lr.render(st, _cam(st.scene[0]), "plt", plts=name)
    got = np.load(npy)
    np.testing.assert_array_equal(got, want)
    assert (got < 0.99).any()
    png = np.asarray(Image.open(tmp_path / "p.png"))
    np.testing.assert_array_equal(png, to_srgb8(want))


def test_exposure_scales_the_png_not_the_npy(baked, tmp_path):
    assert _run(["render", baked, "--shading", "plt", "--size", "48x32", "--aa", "1",
                 "--exposure", "2", "-o", tmp_path / "e.png", "--npy", tmp_path / "e.npy",
                 "-q"]) == 0
    lin = np.load(tmp_path / "e.npy")
    np.testing.assert_array_equal(np.asarray(Image.open(tmp_path / "e.png")), to_srgb8(lin, 2.0))


def _several_vq(baked, tmp_path):
    p = tmp_path / "two.zarr"
    shutil.copytree(baked, p)
    compress_store(ls.open(p, "r+"), vq=2, cull=False, progress=False)
    return p


def _unbaked(baked, tmp_path):
    p = tmp_path / "unbaked.zarr"
    ls.create(p, examples.cracked_block(4, 4, 3))
    return p


def _incomplete(baked, tmp_path):
    p = tmp_path / "half.zarr"
    st = ls.create(p, examples.cracked_block(4, 4, 3))
    w = st.begin_bake(0, {"model": "ao", "samples": 1}, n=st.frame_n(0), res=4, chunk_size=8)
    w.write_chunk(0, np.full((8, 4, 4), 0.5, np.float32))
    return p


def _second_frame_unbaked(baked, tmp_path):
    p = tmp_path / "two_frames.zarr"
    s = luxel.Scene([examples.cracked_block(4, 4, 3, seed=k)[0] for k in range(2)])
    st = ls.create(p, s)
    bake_to_store(st, AmbientOcclusion(), 4, 1, 0, frames=[0], progress=False)
    return p


@pytest.mark.parametrize("make, extra, code, msg", [
    (None, ["--plt", "vq8"], 1, "frame 0: no representation 'vq8' (has: cull, pca4, vq4"),
    (_several_vq, ["--plt", "vq"], 1, "frame 0: several vq representations (vq2, vq4); name one"),
    (_unbaked, [], 1, "frame 0: no PLTs (baked textures); run `luxel bake"),
    (_unbaked, ["--plt", "pca"], 1, "frame 0: no pca representation (has: none)"),
    (_incomplete, [], 1, "frame 0: the bake is incomplete (1 of"),
    (_second_frame_unbaked, ["--frames", "0:2"], 1, "frame 1: no PLTs"),
    (None, ["--frames", "0:5"], 2, "goes beyond the data"),
    (None, ["--frames", "3"], 2, "frame 3 is out of range"),
    (None, ["--shading", "phong", "--plt", "vq"], 2, "--plt applies to --shading plt"),
    (None, ["--samples", "4"], 2, "--samples apply to --shading reference"),
    (None, ["--radius", "2"], 2, "--radius apply to particle files"),
])
def test_store_errors_write_nothing(baked, tmp_path, capsys, make, extra, code, msg):
    store = make(baked, tmp_path) if make else baked
    out = tmp_path / "out"
    args = ["render", store, "--size", "32x24", "-o", out / "f_%02d.png", "-q"]
    if "--shading" not in extra:
        args += ["--shading", "plt"]
    assert _run(args + extra) == code
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.strip()]
    assert msg in lines[-1] and "Traceback" not in err
    if code == 1:
        assert len(lines) == 1 and str(store) in lines[0]
    assert not out.exists()


def test_plt_needs_a_store(xyz, tmp_path, capsys):
    assert _run(["render", xyz, "--shading", "plt", "-o", tmp_path / "x.png"]) == 2
    assert f"{xyz} is a particle file" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()


def test_orbit_of_one_frame(baked, tmp_path):
    d = tmp_path / "orb"
    assert _run(["render", baked, "--orbit", "4", "--size", "48x32", "-o", d / "o_%02d.png",
                 "--npy", d / "o_%02d.npy", "--shading", "phong", "-q"]) == 0
    assert _files(d) == [f"o_{k:02d}.{e}" for k in range(4) for e in ("npy", "png")]
    f = ls.open(baked).scene[0]
    cams = _cam(f).orbit(4)
    for k in (0, 3):
        want = lr.render(f, cams[k], "phong", supersample=2)
        np.testing.assert_array_equal(np.load(d / f"o_{k:02d}.npy"), want)
    assert not np.array_equal(np.load(d / "o_00.npy"), np.load(d / "o_01.npy"))


def test_series_fixed_camera_is_fitted_to_the_first_frame(xyz, tmp_path):
    d = tmp_path / "seq"
    assert _run(["render", xyz, "--radius", "0.8", "--frames", "1:3", "--size", "32x24",
                 "--aa", "1", "--npy", d / "f_%d.npy", "-o", d / "f_%d.png", "-q"]) == 0
    assert _files(d) == ["f_1.npy", "f_1.png", "f_2.npy", "f_2.png"]  # named by data frame
    s = luxel.read(xyz, radius=0.8)
    cam = _cam(s[1], 32, 24)
    for k in (1, 2):
        np.testing.assert_array_equal(np.load(d / f"f_{k}.npy"),
                                      lr.render(s[k], cam, "phong-shadows"))


@pytest.mark.parametrize("n, step", [(None, 3), ("6", 6)])
def test_orbit_over_a_series(xyz, tmp_path, n, step):
    d = tmp_path / "seq"
    assert _run(["render", xyz, "--radius", "0.8", "--frames", "0:3", "--orbit"]
                + ([n] if n else []) + ["--size", "32x24", "--aa", "1", "--npy", d / "f_%d.npy",
                                        "-o", d / "f_%d.png", "-q"]) == 0
    s = luxel.read(xyz, radius=0.8)
    cams = _cam(s[0], 32, 24).orbit(step)
    for k in range(3):
        np.testing.assert_array_equal(np.load(d / f"f_{k}.npy"),
                                      lr.render(s[k], cams[k], "phong-shadows"))


def test_camera_path(baked, tmp_path, capsys):
    f = ls.open(baked).scene[0]
    base = _cam(f)
    eye2 = tuple(np.array(base.eye) * 0.8 + np.array([3.0, 0.0, 0.0]))
    path = tmp_path / "path.json"
    path.write_text(json.dumps({"keyframes": [
        {"frame": 0, "eye": list(base.eye)},
        {"frame": 3, "eye": list(eye2), "fov": 25}]}))
    d = tmp_path / "p"
    assert _run(["render", baked, "--camera-path", path, "--size", "48x32", "--aa", "1",
                 "--shading", "phong", "-o", d / "p_%d.png", "--npy", d / "p_%d.npy", "-q"]) == 0
    assert _files(d) == [f"p_{k}.{e}" for k in range(4) for e in ("npy", "png")]
    # keyframes are hit exactly; a missing target is the fitted view's
    end = Camera(eye2, base.target, base.up, 25, 48, 32)
    np.testing.assert_array_equal(np.load(d / "p_3.npy"), lr.render(f, end, "phong"))
    np.testing.assert_array_equal(np.load(d / "p_0.npy"), lr.render(f, base, "phong"))
    bad = tmp_path / "bad.json"
    bad.write_text('[{"frame": 0}]')
    assert _run(["render", baked, "--camera-path", bad, "-o", tmp_path / "b" / "x.png"]) == 1
    assert f"{bad}: keyframe 0: needs \"eye\"" in capsys.readouterr().err
    assert not (tmp_path / "b").exists()


def test_movie_only(baked, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert _run(["render", baked, "--orbit", "5", "--size", "48x32", "--shading", "plt",
                 "--plt", "vq", "--aa", "1", "--movie", "m.mp4", "--fps", "10", "-q"]) == 0
    assert _files(tmp_path) == ["m.mp4"]  # no PNGs without -o
    v = iio.imread("m.mp4")
    assert v.shape == (5, 32, 48, 3)
    assert iio.immeta("m.mp4")["fps"] == pytest.approx(10)
    st = ls.open(baked)
    cams = _cam(st.scene[0]).orbit(5)
    for k in (0, 4):
        want = to_srgb8(lr.render(st, cams[k], "plt", plts="vq4")).astype(int)
        assert np.abs(v[k].astype(int) - want).mean() < 4  # H.264, CRF 18


def test_movie_and_pngs(xyz, tmp_path):
    assert _run(["render", xyz, "--radius", "0.8", "--frames", "0:3", "--size", "31x23",
                 "--aa", "1", "-o", tmp_path / "f_%d.png", "--movie", tmp_path / "m.mov",
                 "-q"]) == 0
    assert _files(tmp_path) == ["f_0.png", "f_1.png", "f_2.png", "m.mov"]
    assert iio.imread(tmp_path / "m.mov").shape == (3, 24, 32, 3)  # odd sizes padded


def test_bench_prints_one_json_line_and_writes_nothing(baked, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert _run(["render", baked, "--orbit", "3", "--bench", "--size", "32x24", "--shading",
                 "plt", "--plt", "pca", "--threads", "1"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1
    r = json.loads(out[0])
    assert r["fps"] > 0 and r["frames"] == 3 and r["seconds"] > 0
    assert r["fps"] == pytest.approx(3 / r["seconds"], rel=1e-3)
    assert (r["shading"], r["plt"], r["particles"], r["size"], r["threads"], r["aa"]) == \
        ("plt", "pca4", ls.open(baked).frame_n(0), "32x24", 1, 1)
    assert _files(tmp_path) == []
    assert _run(["render", baked, "--bench", "-q"]) == 2
    assert "--bench needs --orbit N" in capsys.readouterr().err


@pytest.mark.parametrize("extra, code, msg", [
    (["--eye", "{p0}"], 1, "frame 0: the camera eye (%s) is inside particle 0"),
    (["--eye", "0,0,100", "--target", "0,0,200", "--up", "0,1,0"], 1,
     "frame 0: the camera sees no particle (eye (0, 0, 100), looking at (0, 0, 200)"),
    (["--orbit", "4", "--camera-path", "x.json"], 2, "--orbit or --camera-path"),
    (["--orbit", "-1"], 2, "--orbit N needs N >= 1"),
    (["--time-budget", "3", "--shading", "phong"], 2, "--time-budget apply to --shading ref"),
    (["--bounces", "2", "--shading", "reference-ao"], 2, "--bounces apply to --shading reference-di"),
    (["--max-distance", "2", "--shading", "reference-di"], 2, "--max-distance applies to --shading reference-ao"),
    (["--sun", "0,0,1:3", "--shading", "reference-ao"], 2, "--sun needs --shading reference-di"),
    (["--frames", "0:2", "-o", "{tmp}/same.png", "--orbit", "2", "--camera-path", "y"], 2, "not both"),
    (["--exposure", "0"], 2, "--exposure must be positive"),
    (["--movie", "{tmp}/out/m.mp4", "--crf", "60"], 2, "--crf must be in 0..51"),
])
def test_camera_and_option_errors_write_nothing(xyz, tmp_path, capsys, extra, code, msg):
    p0 = luxel.read(xyz, radius=0.8)[0].positions[0]
    eye = ",".join(f"{x:.5f}" for x in p0)
    extra = [a.format(p0=eye, tmp=tmp_path) for a in extra]
    msg = msg % ", ".join(f"{float(f'{x:.5f}'):.4g}" for x in p0) if "%s" in msg else msg
    out = tmp_path / "out"
    assert _run(["render", xyz, "--radius", "0.8", "--size", "32x24", "-o", out / "x.png",
                 "-q"] + extra) == code
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.strip()]
    assert msg in lines[-1] and "Traceback" not in err, err
    if code == 1:
        assert len(lines) == 1 and str(xyz) in lines[0]
    assert not out.exists()


def test_ctrl_c_keeps_finished_frames_and_writes_no_movie(baked, tmp_path, monkeypatch, capsys):
    real = lr.Renderer.render
    calls = []

    def render(self, *a, **kw):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(self, *a, **kw)

    monkeypatch.setattr(lr.Renderer, "render", render)
    old = tmp_path / "m.mp4"
    old.write_bytes(b"an older movie")
    assert _run(["render", baked, "--orbit", "5", "--size", "32x24", "--aa", "1",
                 "-o", tmp_path / "f_%d.png", "--movie", old]) == 130
    assert _files(tmp_path) == ["f_0.png", "f_1.png", "m.mp4"]
    assert old.read_bytes() == b"an older movie"
    err = capsys.readouterr().err
    assert "the 2 file(s) written are kept" in err and f"{old} was not written" in err
    assert "luxel: interrupted" in err


def test_sigint_in_a_real_process(xyz, tmp_path):
    d = tmp_path / "seq"
    proc = subprocess.Popen(
        [sys.executable, "-m", "luxel.cli", "render", str(xyz), "--radius", "0.8", "--orbit",
         "20000", "--size", "16x16", "--aa", "1", "--shading", "phong", "-o",
         str(d / "f_%05d.png"), "--movie", str(tmp_path / "m.mp4"), "--threads", "1", "-q"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        # SIGINT as in a terminal, also when the test run itself was started in the
        # background with SIGINT ignored (which the child would inherit).
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t0 = time.time()
    while len(_files(d)) < 3 and time.time() - t0 < 120 and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    names = _files(d)
    assert 3 <= len(names) < 20000
    assert all(not n.startswith(".") for n in names)  # no temporary files left
    for n in names:
        assert np.asarray(Image.open(d / n)).shape == (16, 16, 3)
    assert _files(tmp_path) == ["seq"]  # no movie, no partial movie


@pytest.mark.parametrize("shading, extra, model", [
    ("reference-ao", ["--max-distance", "3"], luxel.AmbientOcclusion(3.0)),
    ("reference-di", ["--bounces", "1", "--albedo", "0.5", "--sun", "1,-1,2:2"],
     luxel.DiffuseInterreflection(1, 0.5, 1.0, luxel.Sun((1, -1, 2), 2.0))),
])
def test_reference_shadings_equal_the_api(baked, xyz, tmp_path, shading, extra, model):
    for src in (baked, xyz):
        npy = tmp_path / "r.npy"
        args = ["render", src, "--shading", shading, "--samples", "2", "--seed", "3",
                "--size", "24x16", "-o", tmp_path / "r.png", "--npy", npy, "-q"] + extra
        if src == xyz:
            args += ["--radius", "0.8"]
        assert _run(args) == 0
        f = ls.open(baked).scene[0] if src == baked else luxel.read(xyz, radius=0.8)[0]
        want = lr.render(f, _cam(f, 24, 16), shading, model=model, samples=2, seed=3)
        np.testing.assert_array_equal(np.load(npy), want)
        assert (want < 0.99).any()


def test_plt_series_with_prefetched_textures(tmp_path):
    p = tmp_path / "three.zarr"
    s = luxel.Scene([examples.cracked_block(4, 4, 3, seed=k)[0] for k in range(3)])
    bake_to_store(ls.create(p, s), AmbientOcclusion(), 4, 1, 0, progress=False)
    compress_store(ls.open(p, "r+"), vq=2, cull=False, progress=False)
    d = tmp_path / "out"
    assert _run(["render", p, "--shading", "plt", "--plt", "vq", "--frames", "0:3", "--size",
                 "32x24", "--aa", "1", "--npy", d / "f_%d.npy", "--movie", d / "m.mp4",
                 "-q"]) == 0
    assert _files(d) == ["f_0.npy", "f_1.npy", "f_2.npy", "m.mp4"]
    st = ls.open(p)
    cam = _cam(st.scene[0], 32, 24)
    for k in range(3):
        np.testing.assert_array_equal(np.load(d / f"f_{k}.npy"),
                                      lr.render(st, cam, "plt", frame=k, plts="vq2"))
    assert iio.imread(d / "m.mp4").shape == (3, 24, 32, 3)
