"""Viewer frame rates: WebGL2 in headless Chromium, and the server-side rendering mode.

    python bench/bench_view.py                       # 0.5M particles, 1024x1024 (the issue's target)
    python bench/bench_view.py --scene 20,20,12 --size 256 --seconds 2     # a quick check
    python bench/bench_view.py --store OUT.zarr      # a real baked store instead

Without ``--store`` it builds a store of ``cracked_block(NX, NY, NZ)`` whose PLTs are
seeded synthetic AO-like textures (``luxel.compress.synthetic``; frame rates do not depend
on texture content) plus a ``pca8`` representation, in a temporary folder.

Client rows: the page orbits the camera 1 degree per frame for ``--seconds`` and counts
frames drawn, read back (one pixel, which waits for the GPU process) and shown at the next
display refresh; ``draw ms`` is the time from draw call to read-back. In Chromium with Mesa's llvmpipe
(``--use-gl=angle --use-angle=gl-egl``) and, as the baseline, Chromium's default software
GL (SwiftShader). Server rows: the same orbit in the server-side mode, frames rendered by
``luxel.render``, JPEG-encoded, sent over the WebSocket, decoded and drawn by the page;
baseline: ``luxel.render`` alone on the same views (the end-to-end cost of streaming).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

CHROMIUM = "/usr/bin/chromium"
BASE_FLAGS = ["--no-sandbox", "--disable-quic", "--no-first-run", "--disable-background-networking",
              "--disable-component-update", "--disable-sync"]
LLVMPIPE = ["--use-gl=angle", "--use-angle=gl-egl", "--ignore-gpu-blocklist"]


def synthetic_store(path: Path, dims: tuple[int, int, int]) -> Path:
    """A store of cracked_block(*dims) with synthetic 16x16 textures and pca8."""
    import luxel.store as ls
    from luxel import examples
    from luxel.compress import compress_store
    from luxel.compress.synthetic import textures

    scene = examples.cracked_block(*dims)
    n = len(scene[0])
    st = ls.create(path, scene, overwrite=True)
    w = st.begin_bake(0, {"model": "synthetic", "parametrization": "latlong"}, n=n, res=16,
                      chunk_size=65536)
    for c in w.pending():
        s, e = w.chunk_range(c)
        w.write_chunk(c, textures(e - s, res=16, seed=c))
    w.finish()
    compress_store(st, pca=8, cull=False, progress=False)
    return path


def client_fps(url: str, flags: list[str], size: int, seconds: float, modes) -> list[dict]:
    from playwright.sync_api import sync_playwright

    out = []
    with sync_playwright() as p, tempfile.TemporaryDirectory() as prof:
        ctx = p.chromium.launch_persistent_context(prof, executable_path=CHROMIUM, headless=True,
                                                   args=BASE_FLAGS + flags,
                                                   viewport={"width": size + 40, "height": size + 120})
        pg = ctx.new_page()
        pg.goto(f"{url}?render=client&size={size}x{size}", timeout=600_000)
        pg.evaluate("window.luxel.ready")
        renderer = pg.evaluate("window.luxel.info()")["renderer"]
        for mode, rep in modes:
            t0 = time.perf_counter()
            pg.evaluate(f"window.luxel.set({{mode: '{mode}', rep: '{rep}'}})")
            load = time.perf_counter() - t0
            pg.evaluate("window.luxel.benchmark(0.5)")  # warm-up (shader compile, first upload)
            r = pg.evaluate(f"window.luxel.benchmark({seconds})")
            out.append({"mode": mode, "rep": rep, "fps": r["fps"], "frames": r["frames"],
                        "draw_ms": r["draw_ms"], "renderer": renderer, "load_s": load})
        ctx.close()
    return out


def server_fps(url: str, size: int, seconds: float, modes) -> list[dict]:
    from playwright.sync_api import sync_playwright

    out = []
    with sync_playwright() as p, tempfile.TemporaryDirectory() as prof:
        ctx = p.chromium.launch_persistent_context(prof, executable_path=CHROMIUM, headless=True,
                                                   args=BASE_FLAGS + ["--disable-gpu"],
                                                   viewport={"width": size + 40, "height": size + 120})
        pg = ctx.new_page()
        pg.goto(f"{url}?render=server&size={size}x{size}", timeout=600_000)
        pg.evaluate("window.luxel.ready")
        for mode, rep in modes:
            pg.evaluate(f"window.luxel.set({{mode: '{mode}', rep: '{rep}'}})")
            pg.evaluate("window.luxel.benchmark(1)")  # warm-up: compile, caches
            r = pg.evaluate(f"window.luxel.benchmark({seconds})")
            out.append({"mode": mode, "rep": rep, "fps": r["fps"], "frames": r["frames"]})
        ctx.close()
    return out


def render_only_fps(store, size: int, seconds: float, mode: str, rep: str) -> float:
    """luxel.render alone on the viewer's default view, orbiting 1 degree per frame."""
    import luxel
    from luxel.rendering import load_plts, renderer_for

    f = store.scene[0]
    cam = luxel.Camera.fit(f, width=size, height=size)
    kw = {"plts": load_plts(store, 0, rep)} if mode == "plt" else {}
    buf = np.empty((size, size, 3), np.float32)
    acc = renderer_for(f).accel
    for c in cam.orbit(3):  # warm-up: compilation, caches
        luxel.render(f, c, mode, out=buf, accel=acc, **kw)
    cams = cam.orbit(360)
    t0 = time.perf_counter()
    n = 0
    while time.perf_counter() - t0 < seconds:
        luxel.render(f, cams[n % 360], mode, out=buf, accel=acc, **kw)
        n += 1
    return n / (time.perf_counter() - t0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--store", help="a baked store (default: a synthetic one)")
    ap.add_argument("--scene", default="90,90,64", help="cracked_block dims (default 0.5M)")
    ap.add_argument("--size", type=int, default=1024, help="image edge in pixels")
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--no-swiftshader", action="store_true", help="skip the SwiftShader baseline")
    args = ap.parse_args(argv)
    if not Path(CHROMIUM).exists():
        print(f"bench_view: needs Chromium at {CHROMIUM} (apt-get install chromium)", file=sys.stderr)
        return 2

    import luxel
    from luxel.view import ViewServer

    with tempfile.TemporaryDirectory() as tmp:
        if args.store:
            path = Path(args.store)
        else:
            dims = tuple(int(x) for x in args.scene.split(","))
            t0 = time.perf_counter()
            path = synthetic_store(Path(tmp) / "bench.zarr", dims)
            print(f"synthetic store: cracked_block{dims}, {time.perf_counter() - t0:.1f} s",
                  file=sys.stderr)
        st = luxel.open(path)
        reps = st.reps(0)
        n = st.frame_n(0)
        modes = [("plt", "raw")] + [("plt", r) for r in reps if r != "cull"] + \
                [("phong", "raw"), ("phong-shadows", "raw")]
        with ViewServer(st) as srv:
            rows = client_fps(srv.url, LLVMPIPE, args.size, args.seconds, modes)
            base = {} if args.no_swiftshader else {
                (r["mode"], r["rep"]): r for r in client_fps(srv.url, [], args.size,
                                                             args.seconds, modes)}
            smodes = [("phong", "raw"), ("phong-shadows", "raw"), ("plt", "raw")] + \
                     [("plt", r) for r in reps if r.startswith(("vq", "pca"))]
            srows = server_fps(srv.url, args.size, args.seconds, smodes)
        print(f"\nN = {n}, {args.size}x{args.size}, {os.cpu_count()} cores, "
              f"{args.seconds:g} s per row")
        print(f"client renderer: {rows[0]['renderer']}\n")
        print("| back end | mode | textures | fps | draw ms | SwiftShader fps (baseline) | ratio | load s |")
        print("|---|---|---|---|---|---|---|---|")
        for r in rows:
            b = base.get((r["mode"], r["rep"]))
            bf = f"{b['fps']:.1f}" if b else "-"
            ratio = f"{r['fps'] / b['fps']:.1f}" if b and b["fps"] > 0 else "-"
            rep = r["rep"] if r["mode"] == "plt" else "-"
            print(f"| WebGL2 llvmpipe | {r['mode']} | {rep} | {r['fps']:.1f} | {r['draw_ms']:.0f} | "
                  f"{bf} | {ratio} | {r['load_s']:.1f} |")
        print("\n| back end | mode | textures | end-to-end fps | luxel.render alone fps (baseline) | ratio |")
        print("|---|---|---|---|---|---|")
        for r in srows:
            alone = render_only_fps(st, args.size, min(args.seconds, 3.0), r["mode"], r["rep"])
            rep = r["rep"] if r["mode"] == "plt" else "-"
            print(f"| server (JPEG q85) | {r['mode']} | {rep} | {r['fps']:.1f} | {alone:.1f} | "
                  f"{r['fps'] / alone:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
