"""Sharing the cores: server-side frames while the viewer's background bake runs.

Renders the same 1024x768 Phong + shadows view through the viewer's RemoteRenderer (render
+ sRGB + JPEG) for ``--seconds`` each: with no bake, with the bake's child process running
beside it, and with the child paused while each frame renders (what the viewer does,
``LiveBake.paused``). Prints frames per second and the median frame time of each, and the
bake's progress (chunks finished) during each phase.

    python bench/bench_view_bake_share.py FILE [--seconds 10]
"""

from __future__ import annotations

import argparse
import contextlib
import shutil
import statistics
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("file", type=Path)
    ap.add_argument("--seconds", type=float, default=10.0)
    a = ap.parse_args()
    from luxel.view.data import Source
    from luxel.view.live import LiveBake, store_for
    from luxel.view.remote import RemoteRenderer
    from luxel.view.warmup import Warmup

    store_path = a.file.with_name(a.file.stem + "-share.zarr")
    shutil.rmtree(store_path, ignore_errors=True)
    st = store_for(a.file, store_path)
    src = Source(st)
    remote = RemoteRenderer(src)
    Warmup(remote, partial=False).run()
    w = Warmup(remote)
    req = dict(w._request("phong-shadows"), width=1024, height=768)
    bake = LiveBake(st, "ao")

    def done() -> int:
        s = st.plt_status(0)
        return 0 if s is None else int(s["chunks_done"])

    def phase(name: str, paused: bool) -> None:
        times = []
        c0, t0 = done(), time.perf_counter()
        while time.perf_counter() - t0 < a.seconds:
            t = time.perf_counter()
            with bake.paused() if paused else contextlib.nullcontext():
                h, _ = remote.render(req)
            assert not h.get("error"), h
            times.append(time.perf_counter() - t)
        dt = time.perf_counter() - t0
        print(f"| {name} | {len(times) / dt:.2f} | {1e3 * statistics.median(times):.0f} | "
              f"{done() - c0} |", flush=True)

    print("| phase | frames/s | median ms | bake chunks finished meanwhile |\n|---|---|---|---|")
    phase("no bake", False)
    bake.start()
    time.sleep(8.0)  # the child's start and kernel load
    phase("bake running", False)
    phase("bake paused while each frame renders", True)
    c0, t0 = done(), time.perf_counter()
    time.sleep(a.seconds)
    print(f"| (no frames: the bake alone) | - | - | {done() - c0} |")
    bake.stop()
    shutil.rmtree(store_path, ignore_errors=True)


if __name__ == "__main__":
    main()
