"""Benchmark: BVH build time and traversal speed (primary and shadow rays).

Usage::

    python bench/bench_bvh_build.py [--leaf 4] [--sweep 1,2,4,8] [--quick]

Prints one table per leaf size: build time (min of 3), the baseline ratio build /
``np.argsort`` of N uint64 keys (same run), and single-thread Mrays/s for a 512x512 pinhole
camera (closest hit) and for shadow rays from the hit points (any hit), plus the closest-hit
rate on all threads. Timings are the min of 3 repetitions (the machine is shared).
"""

from __future__ import annotations

import argparse
import math
import time

import numba
import numpy as np

from luxel.accel._bvh import build_bvh, bvh_any_hit, bvh_closest_hit
from luxel.accel._types import BVHAccel
from luxel.config import max_threads, pjit, threads
from luxel.scene.examples import cracked_block, gas

LIGHT = np.array([0.4, -0.3, 0.85]) / np.linalg.norm([0.4, -0.3, 0.85])


@pjit
def _primary(acc, eye, fwd, right, up, tan_half, w, h, hit_idx, hit_t):  # type: ignore[no-untyped-def]
    """Pinhole camera, pixel (0, 0) top-left; one ray per pixel centre."""
    aspect = w / h
    for j in numba.prange(h):
        v = (1.0 - 2.0 * (j + 0.5) / h) * tan_half
        for i in range(w):
            u = (2.0 * (i + 0.5) / w - 1.0) * tan_half * aspect
            dx = fwd[0] + u * right[0] + v * up[0]
            dy = fwd[1] + u * right[1] + v * up[1]
            dz = fwd[2] + u * right[2] + v * up[2]
            n = math.sqrt(dx * dx + dy * dy + dz * dz)
            k, t = bvh_closest_hit(acc, eye[0], eye[1], eye[2], dx / n, dy / n, dz / n,
                                   math.inf, -1)
            hit_idx[j * w + i] = k
            hit_t[j * w + i] = t


@pjit
def _shadow(acc, eye, fwd, right, up, tan_half, w, h, hit_idx, hit_t, light, lit):  # type: ignore[no-untyped-def]
    """Shadow rays toward ``light`` from the primary hit points (same camera rays)."""
    aspect = w / h
    for j in numba.prange(h):
        v = (1.0 - 2.0 * (j + 0.5) / h) * tan_half
        for i in range(w):
            k = hit_idx[j * w + i]
            if k < 0:
                continue
            u = (2.0 * (i + 0.5) / w - 1.0) * tan_half * aspect
            dx = fwd[0] + u * right[0] + v * up[0]
            dy = fwd[1] + u * right[1] + v * up[1]
            dz = fwd[2] + u * right[2] + v * up[2]
            n = math.sqrt(dx * dx + dy * dy + dz * dz)
            t = hit_t[j * w + i]
            px = eye[0] + t * dx / n
            py = eye[1] + t * dy / n
            pz = eye[2] + t * dz / n
            lit[j * w + i] = not bvh_any_hit(acc, px, py, pz, light[0], light[1], light[2],
                                             math.inf, k)


def camera(centers: np.ndarray) -> tuple[np.ndarray, ...]:
    lo, hi = centers.min(0).astype(np.float64), centers.max(0).astype(np.float64)
    ctr = (lo + hi) / 2
    diag = np.linalg.norm(hi - lo)
    dirn = np.array([1.0, -1.3, 0.9]) / np.linalg.norm([1.0, -1.3, 0.9])
    eye = ctr + 1.6 * diag * dirn
    fwd = (ctr - eye) / np.linalg.norm(ctr - eye)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    return eye, fwd, right, up


def best_of(fn, reps: int = 3) -> float:  # type: ignore[no-untyped-def]
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return min(ts)


def trace(acc: BVHAccel, w: int = 512, h: int = 512, reps: int = 3) -> tuple[float, ...]:
    """(Mrays/s closest 1T, Mrays/s any 1T, Mrays/s closest all threads, hit fraction, lit fraction)."""
    eye, fwd, right, up = camera(acc.centers)
    th = math.tan(math.radians(30.0) / 2)
    idx = np.empty(w * h, np.int64)
    tt = np.empty(w * h, np.float64)
    lit = np.zeros(w * h, np.bool_)
    args = (acc, eye, fwd, right, up, th, w, h, idx, tt)
    _primary(*args)
    _shadow(*args, LIGHT, lit)
    with threads(1):
        tp = best_of(lambda: _primary(*args), reps)
        ts = best_of(lambda: _shadow(*args, LIGHT, lit), reps)
    tpn = best_of(lambda: _primary(*args), reps)
    nhit = int(np.count_nonzero(idx >= 0))
    return (w * h / tp / 1e6, nhit / ts / 1e6, w * h / tpn / 1e6, nhit / (w * h),
            float(np.count_nonzero(lit[idx >= 0])) / max(nhit, 1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--leaf", type=int, default=4)
    ap.add_argument("--sweep", type=str, default="", help="comma-separated leaf sizes")
    ap.add_argument("--quick", action="store_true", help="skip the 1M scene")
    a = ap.parse_args()
    leaves = [int(x) for x in a.sweep.split(",")] if a.sweep else [a.leaf]

    scenes = [("cracked_block(90,90,64)", lambda: cracked_block(90, 90, 64))]
    if not a.quick:
        scenes.append(("cracked_block(110,110,84)", lambda: cracked_block(110, 110, 84)))
    scenes.append(("gas(500_000, 0.1)", lambda: gas(500_000, 0.1)))
    data = []
    for name, make in scenes:
        f = make()[0]
        data.append((name, f.positions, f.radii))

    build_bvh(data[0][1][:100], data[0][2][:100])  # compile outside the timings
    rng = np.random.default_rng(0)
    print(f"threads available: {max_threads()}; build and trace timings: min of 3")
    for leaf in leaves:
        print(f"\nleaf_size = {leaf}")
        hdr = (f"{'scene':<26} {'N':>9} {'build s':>8} {'argsort s':>9} {'ratio':>6} "
               f"{'nodes':>8} {'Mrays/s closest':>15} {'Mrays/s any':>11} "
               f"{'closest {0}T'.format(max_threads()):>10} {'hit':>5} {'lit':>5}")
        print(hdr)
        print("-" * len(hdr))
        for name, c, r in data:
            n = len(c)
            keys = rng.integers(0, 2**63, n, dtype=np.uint64)
            t_sort = best_of(lambda: np.argsort(keys))
            out = None

            def run() -> None:
                nonlocal out
                out = build_bvh(c, r, leaf)

            t_build = best_of(run)
            assert out is not None
            acc = BVHAccel(c, r, *out)
            mc, ma, mcn, fh, fl = trace(acc)
            print(f"{name:<26} {n:>9} {t_build:>8.3f} {t_sort:>9.3f} {t_build / t_sort:>6.2f} "
                  f"{len(out[2]):>8} {mc:>15.2f} {ma:>11.2f} {mcn:>10.2f} {fh:>5.2f} {fl:>5.2f}")


if __name__ == "__main__":
    main()
