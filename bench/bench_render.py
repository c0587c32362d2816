"""Benchmark: CPU rendering frame rates, the paper's Table 3 protocol (Phong baselines).

Usage::

    .venv/bin/python bench/bench_render.py [--frames 100] [--quick]

For each scene: a ``--frames``-frame orbit around the fitted view at 1024x1024, shading
``phong`` and ``phong-shadows``, on 1 thread and on all threads, ray cast through the default
acceleration structure (grid). Baseline in the same run: the same orbit traced through
the BVH (all threads); the table gives frames per second and the grid/BVH speed ratio, and
the frame rate with splatted visibility (the renderer's default since session 2; shadow rays
still use the grid).
Frames per second are frames / total wall time of the orbit (every frame counted).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from _common import commit, machine, table  # noqa: E402

import luxel  # noqa: E402
from luxel import accel  # noqa: E402
from luxel.config import max_threads  # noqa: E402
from luxel.scene import examples  # noqa: E402


def orbit_fps(frame, cams, shading, acc, threads, visibility="raycast") -> float:
    out = np.empty((cams[0].height, cams[0].width, 3), np.float32)
    kw = dict(accel=acc, threads=threads, out=out, visibility=visibility)
    luxel.render(frame, cams[0], shading, **kw)  # warm
    t = time.perf_counter()
    for c in cams:
        luxel.render(frame, c, shading, **kw)
    return len(cams) / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--quick", action="store_true", help="only the 0.5M block")
    args = ap.parse_args()
    scenes = [("cracked_block(90,90,64)", lambda: examples.cracked_block(90, 90, 64))]
    if not args.quick:
        scenes.append(("cracked_block(110,110,84)", lambda: examples.cracked_block(110, 110, 84)))
    nt = max_threads()
    print(f"# bench_render — {time.strftime('%Y-%m-%d')} — commit {commit()}")
    print(f"# machine: {machine()}")
    print(f"# {args.frames}-frame orbit, {args.size}x{args.size}, fitted camera, default Phong")
    rows = []
    for name, make in scenes:
        f = make()[0]
        cams = luxel.Camera.fit(f, width=args.size, height=args.size).orbit(args.frames)
        grid = accel.build(f, kind="grid")
        bvh = accel.build(f, kind="bvh")
        for shading in ("phong", "phong-shadows"):
            f1 = orbit_fps(f, cams, shading, grid, 1)
            fn = orbit_fps(f, cams, shading, grid, nt)
            fb = orbit_fps(f, cams, shading, bvh, nt)
            fr = orbit_fps(f, cams, shading, grid, nt, "raster")
            rows.append([name, len(f), shading, f"{f1:.1f}", f"{fn:.1f}", f"{fn / f1:.2f}",
                         f"{fb:.1f}", f"{fn / fb:.2f}", f"{fr:.1f}", f"{fr / fn:.2f}"])
            print(f"  {name} {shading} done", file=sys.stderr)
    print(table(["scene", "N", "shading", "fps 1T", f"fps {nt}T", "scaling",
                 f"BVH fps {nt}T (baseline)", "grid/BVH", f"splatted fps {nt}T",
                 "splatted/ray cast"], rows))


if __name__ == "__main__":
    main()
