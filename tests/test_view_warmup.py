"""The viewer's warm-up (luxel/view/warmup.py): its workers compile on a synthetic frame
exactly the kernel specialisations the real frames need (else a worker's work would be
useless and the server would compile again), and the server draws ray-cast frames until
the fused kernels are in.
"""

from __future__ import annotations

import contextlib
import io
import sys

import numpy as np
import pytest

import luxel
from luxel.rendering import Camera, Renderer
from luxel.view import warmup as wu

pytest.importorskip("starlette")

from .test_view_server import build_store  # noqa: E402 - the session's shared store


def _signatures() -> dict[str, set]:
    """Every compiled specialisation of every luxel kernel (module-level dispatchers)."""
    from numba.core.registry import CPUDispatcher

    out: dict[str, set] = {}
    for name, mod in list(sys.modules.items()):
        if not name.startswith("luxel.") or mod is None:
            continue
        for attr, obj in list(vars(mod).items()):
            if isinstance(obj, CPUDispatcher):
                out[f"{obj.py_func.__module__}.{obj.py_func.__qualname__}"] = set(obj.signatures)
    return out


@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    base = tmp_path_factory.getbasetemp()
    return build_store(base), build_store(base, "equal-area")


def test_synthetic_steps_compile_what_real_frames_use(stores):
    # Every step on the workers' synthetic frame (all variants), then the server's steps on
    # real stores (uint8 bake and its cull / VQ / two PCA variants; a float16 bake) and real
    # requests of every representation, a partial bake among them: no new specialisation.
    # As the workers do: NumPy-built acceleration structure and bricks, each step with the
    # other steps' kernels replaced by stand-ins.
    frame = wu.synthetic_frame()
    steps = wu.Steps(Renderer(frame, accel=wu.synthetic_accel(frame),
                              bricks=wu.synthetic_bricks(frame)))
    keys = ["grid", "bricks", "encode", "ray-vis", "ray-shade", "splat-phong"]
    keys += [f"{h}-plt-{v}" for h in ("ray", "splat") for v in wu.VARIANTS]
    for k in keys:
        with wu._skipping(k):
            steps.run(k)
    before = _signatures()
    from luxel.view.data import Source
    from luxel.view.live import PartialTextures
    from luxel.view.remote import RemoteRenderer

    for path in stores:
        src = Source(path)
        remote = RemoteRenderer(src)
        w = wu.Warmup(remote, partial=True, workers=False)
        w.run()
        assert w.state()["failed"] == {} and w.state()["error"] is None
        r = remote.renderer(0)
        f = r.frame
        cam = Camera.fit(f, width=64, height=48)
        q = {"eye": list(cam.eye), "target": list(cam.target), "width": 64, "height": 48}
        for mode in ("phong", "phong-shadows"):
            h, _ = remote.render({**q, "mode": mode, "color_by": "type"})
            assert h.get("error") is None and h["visibility"] == "raster"
        for rep in src.reps(0):
            h, _ = remote.render({**q, "mode": "plt", "rep": rep})
            assert h.get("error") is None and h["visibility"] == "raster", (rep, h)
            for vis in ("raster", "raycast"):
                r.render(cam, "plt", plts=rep, visibility=vis)
        # A bake in progress, as live.partial_textures serves it.
        baked = src.store.plts(0, decode=False)
        done = np.arange(len(f)) % 3 > 0
        pt = PartialTextures(baked.textures, done, src.store.plt_status(0)).plt_source()
        for vis in ("raster", "raycast"):
            r.render(cam, "plt", plts=pt, visibility=vis)
    after = _signatures()
    new = {k: after[k] - before.get(k, set()) for k in after if after[k] - before.get(k, set())}
    assert not new, f"kernels specialised again for the real frames: {new}"


def test_synthetic_structures_have_the_real_types():
    # The workers' NumPy-built acceleration structures and bricks type like the real ones
    # (numba would compile every kernel again for another type), and are valid: they give
    # the real ones' image.
    import numba

    from luxel.rendering._bricks import build_bricks

    frame = wu.synthetic_frame()
    pairs = [(wu.synthetic_accel(frame, k), luxel.accel.build(frame, kind=k))
             for k in ("grid", "bvh")]
    pairs.append((wu.synthetic_bricks(frame), build_bricks(frame.positions, frame.radii)))
    for fake, real in pairs:
        assert type(fake) is type(real)
        assert [numba.typeof(a) for a in fake] == [numba.typeof(a) for a in real]
    cam = Camera((20.0, 30.0, 25.0), (2.5, 2.5, 2.5), (0.0, 0.0, 1.0), 30.0, 64, 48)
    real = Renderer(frame)
    for vis in ("raster", "raycast"):
        for kind in ("grid", "bvh"):
            fake = Renderer(frame, accel=wu.synthetic_accel(frame, kind),
                            bricks=wu.synthetic_bricks(frame))
            for mode in ("phong", "phong-shadows"):
                assert np.array_equal(fake.render(cam, mode, visibility=vis),
                                      real.render(cam, mode, visibility=vis)), (vis, kind, mode)


def test_worker_reports_each_step():
    # In this process (the kernels are cached by now): the skipping stand-ins restore the
    # renderer's kernels afterwards.
    from luxel.rendering import renderer, shadings

    vis, shade, inside = renderer.visibility_kernel, shadings.phong_kernel, renderer.eye_inside
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        wu.worker_main(["--steps", "grid,bricks,encode,ray-vis,ray-shade,ray-plt-u8,"
                        "splat-plt-u8,accel", "--accel", "grid"])
    lines = out.getvalue().split("\n")
    for k in ("grid", "bricks", "encode", "ray-vis", "ray-shade", "ray-plt-u8", "splat-plt-u8",
              "accel"):
        assert f"luxel-warmup done {k}" in lines, out.getvalue()
    assert renderer.visibility_kernel is vis and shadings.phong_kernel is shade
    assert renderer.eye_inside is inside


def test_split_halves_the_first_frame_and_holds_the_rest(monkeypatch):
    # Nothing cached: the first frame's kernels on both workers, the rest after them.
    monkeypatch.setattr(wu, "marked", lambda key: False)
    a, b = wu.split(["accel", "encode", "ray-phong", "splat-phong", "ray-plt-u8",
                     "splat-plt-u8"])
    assert a == ["grid", "ray-vis", "splat-phong"]
    assert b == ["encode", "bricks", "ray-shade", "ray-plt-u8", "splat-plt-u8"]
    first = [k for k in a + b if k in wu.FIRST]
    assert sorted(first) == ["bricks", "encode", "grid", "ray-shade", "ray-vis"]


def test_server_with_workers_draws_ray_cast_until_fused(stores, tmp_path, monkeypatch):
    # No markers in the server's eyes (a fresh folder): it plans workers for every step;
    # they (real subprocesses, the kernels cached) report, the server loads.
    monkeypatch.setattr(wu, "_marker_dir", lambda: tmp_path / "markers")
    from luxel.view.data import Source
    from luxel.view.remote import RemoteRenderer

    remote = RemoteRenderer(Source(stores[0]))
    w = wu.Warmup(remote, partial=True, workers=True)
    assert w.workers
    w.start()
    f = remote.renderer(0).frame
    cam = Camera.fit(f, width=64, height=48)
    q = {"eye": list(cam.eye), "target": list(cam.target), "width": 64, "height": 48,
         "mode": "phong-shadows"}
    h, _ = remote.render(q)  # waits for the first frame's kernels, then draws
    assert h.get("error") is None and h["visibility"] in ("raycast", "raster")
    assert w.first.wait(300) and w.ready.wait(300)
    st = w.state()
    assert st["error"] is None, st
    assert {"grid", "bricks", "ray-vis", "ray-shade", "splat-phong"} <= set(st["compiled"]), st
    assert set(st["steps"]) == set(w._keys)
    assert remote.render(q)[0]["visibility"] == "raster"
    assert (tmp_path / "markers" / "splat-phong").exists()


def test_a_variant_written_later_is_warmed_up_on_demand(stores):
    # The equal-area store holds float16 textures only: no PCA in the plan; a PCA
    # representation (e.g. `luxel compress` while the viewer runs) is warmed up when asked.
    from luxel.view.data import Source
    from luxel.view.remote import RemoteRenderer

    remote = RemoteRenderer(Source(stores[1]))
    w = wu.Warmup(remote, partial=False, workers=False)
    w.run()
    assert "plt-pca" not in w._groups and "plt-f32" in w._groups
    pca = w._steps.fake_textures("pca", False)
    assert w.visibility("plt", pca, timeout=300) in ("raycast", "raster")
    assert "plt-pca" in w._groups
    for _ in range(3000):
        if "splat-plt-pca" in w.state()["steps"]:
            break
        import time

        time.sleep(0.1)
    assert w.visibility("plt", pca) == "raster" and not w.state()["failed"]
