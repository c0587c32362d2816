"""Benchmark: acceleration structures — build time and ray throughput, grid vs BVH.

Usage::

    .venv/bin/python bench/bench_accel.py [--quick]

For each scene: build time of the uniform grid and of the BVH (min of 3), with the ratio to
``np.argsort`` of N random uint64 keys measured in the same run (a baseline that tracks how
fast this machine is today), and primary-ray (closest hit) and shadow-ray (any hit)
throughput for a fitted 1024x1024 camera, one thread and all threads.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numba
import numpy as np

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from _common import best_of, commit, machine, table  # noqa: E402

from luxel import accel  # noqa: E402
from luxel.accel import any_hit  # noqa: E402
from luxel.config import max_threads, pjit, threads  # noqa: E402
from luxel.rendering import Camera, Phong  # noqa: E402
from luxel.rendering._rays import band_order, visibility_kernel  # noqa: E402
from luxel.scene import examples  # noqa: E402


@pjit
def _shadows(acc, raster, hits, depth, light, out):
    h, w = hits.shape
    ex, ey, ez = raster[0], raster[1], raster[2]
    for row in numba.prange(h):
        v = 1.0 - 2.0 * (row + 0.5) / h
        for col in range(w):
            i = hits[row, col]
            if i < 0:
                continue
            u = 2.0 * (col + 0.5) / w - 1.0
            dx = raster[3] + raster[6] * u + raster[9] * v
            dy = raster[4] + raster[7] * u + raster[10] * v
            dz = raster[5] + raster[8] * u + raster[11] * v
            n = math.sqrt(dx * dx + dy * dy + dz * dz)
            t = depth[row, col]
            out[row, col] = any_hit(acc, ex + t * dx / n, ey + t * dy / n, ez + t * dz / n,
                                    light[0], light[1], light[2], math.inf, i)


def rays(acc, cam: Camera, nthreads: int) -> tuple[float, float, float]:
    """(primary Mrays/s, shadow Mrays/s, hit fraction) on ``nthreads`` threads."""
    h, w = cam.height, cam.width
    hits = np.empty((h, w), np.int32)
    depth = np.empty((h, w), np.float64)
    out = np.zeros((h, w), np.bool_)
    light = Phong().world_light(cam)
    raster = cam.raster()
    with threads(nthreads):
        bands = band_order(h, nthreads)
        visibility_kernel(acc, raster, bands, 4, hits, depth)
        _shadows(acc, raster, hits, depth, light, out)
        tp = best_of(lambda: visibility_kernel(acc, raster, bands, 4, hits, depth))
        ts = best_of(lambda: _shadows(acc, raster, hits, depth, light, out))
    nhit = int((hits >= 0).sum())
    return h * w / tp / 1e6, nhit / ts / 1e6, nhit / (h * w)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="only the 0.5M block")
    args = ap.parse_args()
    scenes = [("cracked_block(90,90,64)", lambda: examples.cracked_block(90, 90, 64))]
    if not args.quick:
        scenes += [("cracked_block(110,110,84)", lambda: examples.cracked_block(110, 110, 84)),
                   ("gas(500000, 0.1)", lambda: examples.gas(500_000, 0.1, seed=0)),
                   ("clusters(500000, 12)", lambda: examples.clusters(500_000, 12, seed=0))]
    print(f"# bench_accel — {time.strftime('%Y-%m-%d')} — commit {commit()}")
    print(f"# machine: {machine()}")
    rng = np.random.default_rng(0)
    small = examples.gas(1000, 0.1)[0]
    for kind in ("grid", "bvh"):  # compile outside the timings
        rays(accel.build(small, kind=kind), Camera.fit(small, width=16, height=16), 1)
    rows = []
    nt = max_threads()
    for name, make in scenes:
        f = make()[0]
        n = len(f)
        keys = rng.integers(0, 2**63, n, dtype=np.uint64)
        t_sort = best_of(lambda: np.argsort(keys))
        cam = Camera.fit(f, width=1024, height=1024)
        print(f"  {name}: auto picks {type(accel.build(f)).__name__} "
              f"(grid crowding {accel.grid_crowding(accel.build(f, kind='grid')):.1f})",
              file=sys.stderr)
        for kind in ("grid", "bvh"):
            t_build = best_of(lambda: accel.build(f, kind=kind))
            acc = accel.build(f, kind=kind)
            mem = sum(a.nbytes for a in acc if isinstance(a, np.ndarray)) / 2**20
            p1, s1, hit = rays(acc, cam, 1)
            pn, sn, _ = rays(acc, cam, nt)
            rows.append([name, n, kind, f"{t_build:.3f}", f"{t_build / t_sort:.2f}", f"{mem:.0f}",
                         f"{p1:.1f}", f"{pn:.1f}", f"{s1:.1f}", f"{sn:.1f}", f"{hit:.2f}"])
            print(f"  {name} {kind} done", file=sys.stderr)
    print(table(["scene", "N", "accel", "build s", "build/argsort", "MiB",
                 "primary Mrays/s 1T", f"primary {nt}T", "shadow Mrays/s 1T", f"shadow {nt}T",
                 "hit frac"], rows))


if __name__ == "__main__":
    main()
