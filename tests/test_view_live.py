"""``luxel view FILE``: the background bake, partial textures in both modes, the warm-up.

No browser here (tests/test_view_live_browser.py has the page): the plt shading of a
partial texture set (PLTSource.pending) against Phong + shadows and plt; the viewer as a
real process baking a plain file into the store beside it, killed mid-bake and restarted
(the bake resumes and ends bit-for-bit equal to a one-shot bake); the warm-up's report.
"""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

import luxel
from luxel.rendering import Camera, Renderer
from luxel.rendering.plt import KIND_TABLE, PLTSource

pytestmark = pytest.mark.timeout(600)

#: ~17k particles: 5 chunks of 4096, a few seconds of AO per chunk on 2 cores.
BLOCK = (30, 30, 20)


def write_block(path: Path, dims=BLOCK) -> Path:
    f = luxel.examples.cracked_block(*dims, seed=0)[0]
    np.savez(path, positions=f.positions, radii=f.radii)
    return path


def test_plt_with_pending_particles_is_phong_shadows_there():
    scene = luxel.examples.cracked_block(8, 8, 5, seed=0)
    n = len(scene[0])
    rng = np.random.default_rng(1)
    codes = rng.integers(0, 256, (n, 16 * 16), dtype=np.uint8)
    pending = np.zeros(n, bool)
    pending[: n // 2] = True
    index = np.where(pending, -1, np.arange(n)).astype(np.int32)
    partial = PLTSource(KIND_TABLE, n, 16, 0, "partial", index, tex=codes, factor=1 / 255,
                        pending=pending)
    whole = PLTSource(KIND_TABLE, n, 16, 0, "whole", np.arange(n, dtype=np.int32), tex=codes,
                      factor=1 / 255)
    r = Renderer(scene, 0)
    cam = Camera.fit(scene[0], width=96, height=80)
    img, hits = r.render(cam, "plt", plts=partial, return_hits=True)
    ref_plt = r.render(cam, "plt", plts=whole)
    ref_sh = r.render(cam, "phong-shadows")
    fg = hits >= 0
    pend = np.zeros(hits.shape, bool)
    pend[fg] = pending[hits[fg]]
    assert pend.any() and (fg & ~pend).any()
    np.testing.assert_allclose(img[pend], ref_sh[pend], atol=1e-6)
    np.testing.assert_allclose(img[fg & ~pend], ref_plt[fg & ~pend], atol=1e-6)
    # Two-pass visibility gives the same picture as the fused kernels.
    img2 = r.render(cam, "plt", plts=partial, visibility="raycast")
    assert np.abs(img2 - img)[fg].mean() < 1e-3


def _status(url: str) -> dict:
    with urllib.request.urlopen(url + "api/status", timeout=30) as r:
        return json.load(r)


def _start(file: Path, *extra: str) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen([sys.executable, "-m", "luxel.cli", "view", str(file),
                             "--no-browser", *extra], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    lines = []
    while True:
        line = proc.stdout.readline()
        if not line:
            raise AssertionError("luxel view exited:\n" + "".join(lines))
        lines.append(line)
        if " at http://" in line:
            return proc, line.split(" at ", 1)[1].split()[0].split("?")[0]


def test_view_file_bakes_beside_it_and_resumes_after_kill(tmp_path):
    file = write_block(tmp_path / "block.npz")
    proc, url = _start(file)
    store = tmp_path / "block.zarr"
    try:
        t0 = time.time()
        seen = []
        while time.time() - t0 < 300:
            st = _status(url)
            f = st["bake"]["frames"][0]
            seen.append((st["warmup"]["ready"], f["chunks_done"]))
            if f["chunks_done"] >= 1 and not f["complete"]:
                break
            assert not f["complete"], "the bake finished before it could be interrupted"
            time.sleep(0.2)
        assert seen[0][0] is False or seen[0][1] == 0  # nothing baked before the warm-up
        # The bake starts once the first frame's kernels are in (Phong + shadows; the PLT
        # shader and the fused kernels may go on).
        assert "ray-phong" in st["warmup"]["steps"] and st["warmup"]["error"] is None
        done_before = f["chunks_done"]
    finally:
        proc.send_signal(signal.SIGKILL)  # the viewer dies; its child bake with it (prctl)
        proc.wait(timeout=30)
    time.sleep(1.0)
    mid = luxel.store.open(store).plt_status(0)
    assert done_before <= mid["chunks_done"] < mid["n_chunks"]
    # Restart: the bake resumes from the store (no chunk is redone: done never goes down).
    proc, url = _start(file)
    try:
        t0 = time.time()
        while time.time() - t0 < 300:
            f = _status(url)["bake"]["frames"][0]
            assert f["chunks_done"] >= mid["chunks_done"]
            if f["complete"]:
                break
            time.sleep(0.3)
        assert f["complete"]
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    baked = luxel.store.open(store).plts(0, decode=False)
    got, params = baked.textures, baked.params
    # The same bits as a one-shot bake with the same recipe.
    from luxel.baking import bake_to_store

    ref = luxel.store.create(tmp_path / "ref.zarr", luxel.io.read(file))
    bake_to_store(ref, luxel.AmbientOcclusion(), progress=False)
    want = ref.plts(0, decode=False).textures
    np.testing.assert_array_equal(got, want)


def test_the_frame_on_screen_is_baked_first(tmp_path):
    from luxel.view import ViewServer
    from luxel.view.live import store_for

    f = luxel.examples.cracked_block(12, 12, 8, seed=0)[0]
    pos = np.stack([f.positions, f.positions * 1.01])  # two frames, (T, N, 3)
    file = tmp_path / "two.npz"
    np.savez(file, positions=pos, radii=f.radii)
    st = store_for(file)
    assert st.n_frames == 2
    # Chunks of 128: frame 0 cannot be done before the page's request (within a second of
    # the start; a child needs that to start), however fast the warm-up is.
    with ViewServer(st, bake="ao", bake_options=("--chunk-size", "128")) as srv:
        with urllib.request.urlopen(srv.url + "api/status?frame=1", timeout=30):
            pass  # the page moved to frame 1 (during the warm-up, or as frame 0 starts)
        t0 = time.time()
        while time.time() - t0 < 300:
            fr = _status(srv.url)["bake"]["frames"]
            if fr[1]["complete"]:
                break
            time.sleep(0.2)
        assert fr[1]["complete"] and not fr[0]["complete"], fr
        while time.time() - t0 < 300 and not _status(srv.url)["bake"]["frames"][0]["complete"]:
            time.sleep(0.2)  # and then the rest
        assert _status(srv.url)["bake"]["frames"][0]["complete"]


def test_ordered_writer_lists_chunks_in_the_given_order():
    from luxel.view.live import OrderedWriter

    class W:
        chunk_size = 7

        def pending(self):
            return [0, 1, 2, 4, 5]

    w = OrderedWriter(W(), [5, 3, 1])
    assert w.pending() == [5, 1, 0, 2, 4] and w.chunk_size == 7


def test_visible_chunks_come_first():
    # Particles 0-99 on the left, 100-199 on the right; the view sees only the right.
    from luxel.view.data import Source
    from luxel.view.remote import RemoteRenderer

    g = np.arange(10, dtype=np.float32) * 2.2
    sq = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    left = np.column_stack([sq[:, 0] - 60, sq[:, 1], np.zeros(100)])
    right = np.column_stack([sq[:, 0] + 60, sq[:, 1], np.zeros(100)])
    scene = luxel.Scene(luxel.Frame(np.vstack([left, right]).astype(np.float32),
                                    np.ones(200, np.float32)))
    remote = RemoteRenderer(Source(scene))
    c = right.mean(axis=0)
    eye, target = c + np.array([0.0, -10.0, 60.0]), c
    remote.note_view(0, ",".join(map(str, [*eye, *target, 0, 0, 1, 30, 1.0])))
    assert remote.visible_chunks(0, 50)[:2] == [2, 3]
    remote.note_view(0, "1,2,nan")  # malformed: ignored
    assert remote.visible_chunks(0, 50)[:2] == [2, 3]


def test_bake_child_follows_the_order_and_gives_the_same_bits(tmp_path):
    from luxel.baking import AmbientOcclusion, bake_to_store
    from luxel.view.live import store_for

    file = write_block(tmp_path / "small.npz", (12, 12, 8))
    st = store_for(file)
    n_chunks = -(-st.frame_n(0) // 128)
    order = list(range(n_chunks))[::-1]  # the last chunk first
    proc = subprocess.Popen([sys.executable, "-m", "luxel.view.live", "--order",
                             ",".join(map(str, order)), "--", "bake", str(st.path), "--frames",
                             "0", "--samples", "8", "--chunk-size", "128", "--quiet"])
    seen: list[int] = []
    try:
        while proc.poll() is None:
            status = st.plt_status(0)
            if status is not None and status["chunks_done"]:
                done = st.plts(0, allow_incomplete=True, decode=False).done
                new = [c for c in range(n_chunks) if done[c * 128] and c not in seen]
                seen += sorted(new, key=order.index)  # done between two looks: either way
            time.sleep(0.02)
    finally:
        proc.wait(timeout=300)
    assert proc.returncode == 0
    assert seen and seen[0] == order[0], seen
    ranks = [order.index(c) for c in seen]
    assert ranks == sorted(ranks), seen  # never a later chunk before an earlier one
    ref = luxel.store.create(tmp_path / "ref.zarr", luxel.io.read(file))
    bake_to_store(ref, AmbientOcclusion(), samples=8, chunk_size=128, progress=False)
    np.testing.assert_array_equal(luxel.store.open(st.path).plts(0, decode=False).textures,
                                  ref.plts(0, decode=False).textures)


def test_preview_options_keep_the_model_and_replace_the_sampling():
    from luxel.view.preview import gathers, kernels_of, preview_options

    assert preview_options(["--samples", "16", "--force", "--albedo", "0.5", "--res", "8",
                            "--chunk-size", "512"], 1) == [
        "--albedo", "0.5", "--res", "8", "--estimator", "path", "--samples", "1"]
    assert preview_options(["--mystery", "3"], 1) is None  # unknown: no preview
    assert gathers("di", []) and not gathers("di", ["--estimator", "path"])
    assert not gathers("ao", [])
    assert kernels_of("di", []) == ["di", "gather"] and kernels_of("ao", ["--samples", "4"]) == ["ao"]


def test_preview_fills_in_where_the_real_bake_has_no_chunk(tmp_path):
    from luxel.view import live, preview
    from luxel.view.data import Source

    scene = luxel.examples.cracked_block(8, 8, 5, seed=0)
    n, res, cs = len(scene[0]), 4, 100
    st = luxel.store.create(tmp_path / "s.zarr", scene)
    pv = preview.Previews(st)
    try:
        ps = luxel.store.open(pv.path(0), mode="r+")
        assert ps.frame_n(0) == n
        pw = ps.begin_bake(0, {"model": "di", "estimator": "path"}, n=n, res=res,
                           chunk_size=cs, scale=2.0)
        for c in (0, 1):
            pw.write_chunk(c, np.full((cs, res, res), 0.5, np.float32))
        # Before the real bake begins: the preview alone, served as a bake in progress.
        pt = live.partial_textures(st, 0)
        assert pt.state[:3].tolist() == [1, 1, 0] and pt.done.sum() == 2 * cs
        assert Source(st).reps(0) == ["raw"]
        assert live.bake_status(st, 0)["complete"] is False
        w = st.begin_bake(0, {"model": "di"}, n=n, res=res, chunk_size=cs, scale=2.0)
        w.write_chunk(1, np.full((cs, res, res), 1.0, np.float32))
        pt = live.partial_textures(st, 0)
        assert pt.state[:3].tolist() == [1, 2, 0]
        real = st.plts(0, allow_incomplete=True, decode=False).textures
        pcodes = ps.plts(0, allow_incomplete=True, decode=False).textures
        np.testing.assert_array_equal(pt.codes[:cs], pcodes[:cs])  # preview where not baked
        np.testing.assert_array_equal(pt.codes[cs:2 * cs], real[cs:2 * cs])  # the real bake
        assert not pt.done[2 * cs:3 * cs].any()
        meta = Source(st).textures(0, "raw").meta()["partial"]
        assert meta["chunks_done"] == 1 and meta["state"][:3] == "120"
        pv.drop(0)  # gone: the real bake alone
        assert live.partial_textures(st, 0).state[:3].tolist() == [0, 2, 0]
    finally:
        pv.close()
    # A preview stored otherwise (another scale) is never mixed in.
    pv = preview.Previews(st)
    try:
        ps = luxel.store.open(pv.path(0), mode="r+")
        ps.begin_bake(0, {"model": "di"}, n=n, res=res, chunk_size=cs, scale=3.0).write_chunk(
            0, np.zeros((cs, res, res), np.float32))
        assert live.partial_textures(st, 0).state[:3].tolist() == [0, 2, 0]
    finally:
        pv.close()
    assert not pv._dir.exists()
    # A folder left by a viewer that died (its owner gone) is removed by the next one.
    import os
    import tempfile

    dead = Path(tempfile.mkdtemp(prefix=preview._PREFIX))
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    (dead / "owner").write_text(str(child.pid))
    alive = Path(tempfile.mkdtemp(prefix=preview._PREFIX))
    (alive / "owner").write_text(str(os.getpid()))
    preview._sweep()
    assert not dead.exists() and alive.exists()
    shutil.rmtree(alive)


def test_di_view_shows_a_preview_first_and_ends_in_the_one_shot_bits(tmp_path):
    from luxel.baking import DiffuseInterreflection, Recipe, bake_to_store
    from luxel.view import ViewServer, preview
    from luxel.view.live import store_for

    file = write_block(tmp_path / "small.npz", (12, 12, 8))
    st = store_for(file)
    opts = ("--samples", "4", "--prepass-samples", "2", "--chunk-size", "256")
    seen = []
    with ViewServer(st, bake="di", bake_options=opts) as srv:
        t0 = time.time()
        while time.time() - t0 < 300:
            f = _status(srv.url)["bake"]["frames"][0]
            seen.append((f.get("preview_chunks_done"), f["chunks_done"], f["n_chunks"]))
            if f["complete"]:
                break
            time.sleep(0.1)
        assert f["complete"], seen
        tmp = srv.bake._previews._dir
        t1 = time.time()  # dropped once the real bake is done (when its child has exited)
        while preview.preview_status(st, 0) is not None and time.time() - t1 < 30:
            time.sleep(0.1)
        assert preview.preview_status(st, 0) is None
    assert tmp is not None and not tmp.exists()  # and removed
    n_chunks = -(-st.frame_n(0) // 256)
    # The whole preview was shown before the real bake's first chunk.
    assert (n_chunks, 0, n_chunks) in seen, seen
    ref = luxel.store.create(tmp_path / "ref.zarr", luxel.io.read(file))
    bake_to_store(ref, Recipe(DiffuseInterreflection(), 16, 4, "gather", 2), progress=False)
    np.testing.assert_array_equal(luxel.store.open(st.path).plts(0, decode=False).textures,
                                  ref.plts(0, decode=False).textures)
