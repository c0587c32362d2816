"""Benchmark: the bake — speed and quality of AO and DI textures on the paper's scale.

Usage::

    .venv/bin/python bench/bench_bake.py [--full-ao] [--chunks 12] [--subset 150]

Scene ``cracked_block(90, 90, 64)`` (~0.5M particles, the size of the paper's Bullet data
set), 16x16 textures, default sample counts.

* Quality: on a random subset of particles, the RMSE of the textures against a reference
  baked with 1024 samples per texel (another seed), next to the RMSE of 49 independent
  uniformly random samples per texel (``sampler="random"``, the bar to meet).
* Speed: a full-frame time is measured on ``--chunks`` chunks of 4096 particles spread
  evenly through the block (interior, faces and crack in proportion) and scaled to the whole
  frame; ``--full-ao`` also bakes the whole frame with AO end to end. Rays per second per
  core, the 1 -> 2 thread scaling and the peak resident memory are reported; the ~1M block
  (110, 110, 84) is extrapolated the same way.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time

import numpy as np

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from _common import commit, machine, table  # noqa: E402

from luxel import accel  # noqa: E402
from luxel.bake import (DEFAULT_SAMPLES, AmbientOcclusion, DiffuseInterreflection,  # noqa: E402
                        bake_chunk, bake_frame, neighbours_for)
from luxel.config import max_threads, threads  # noqa: E402
from luxel.scene import examples  # noqa: E402

RES = 16


def subset_textures(acc, nb, model, idx, samples, seed, sampler="sobol"):
    return np.concatenate([bake_chunk(acc, model, int(p), int(p) + 1, RES, samples, seed,
                                      "latlong", sampler, nb)[0] for p in idx])


def quality(acc, nb, model, idx, samples, seeds=(1, 2, 3)):
    """(RMSE of ours, RMSE of the 49-iid bar), each the mean over ``seeds``: a bar estimated
    from one draw on a few hundred particles moves by ~10% with the draw (docs/bake.md)."""
    ref = subset_textures(acc, nb, model, idx, 1024, 7777)
    rmse = lambda t: float(np.sqrt(np.mean((t - ref) ** 2)))  # noqa: E731
    ours = [rmse(subset_textures(acc, nb, model, idx, samples, s)) for s in seeds]
    bar = [rmse(subset_textures(acc, nb, model, idx, 49, s, "random")) for s in seeds]
    return float(np.mean(ours)), float(np.mean(bar))


def chunk_rate(acc, nb, model, n, samples, nchunks, nthreads, chunk=4096):
    """(seconds per particle, rays per second) over nchunks evenly spread chunks."""
    starts = np.linspace(0, n - chunk, nchunks).astype(int)
    bake_chunk(acc, model, 0, 8, RES, samples, 0, neighbours=nb)  # compiled
    rays = 0
    with threads(nthreads):
        t = time.perf_counter()
        for s in starts:
            _, r = bake_chunk(acc, model, int(s), int(s) + chunk, RES, samples, 0, neighbours=nb)
            rays += r
        dt = time.perf_counter() - t
    return dt / (nchunks * chunk), rays / dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--chunks", type=int, default=12)
    ap.add_argument("--subset", type=int, default=300)
    ap.add_argument("--full-ao", action="store_true")
    ap.add_argument("--quality-only", action="store_true", help="skip the speed measurements")
    args = ap.parse_args()
    nt = max_threads()
    print(f"# bench_bake — {time.strftime('%Y-%m-%d')} — commit {commit()}")
    print(f"# machine: {machine()}")
    f = examples.cracked_block(90, 90, 64)[0]
    n = len(f)
    t = time.perf_counter()
    acc = accel.build(f)
    nbs = {m: neighbours_for(acc, m) for m in (AmbientOcclusion(), DiffuseInterreflection())}
    setup = time.perf_counter() - t
    n1m = len(examples.cracked_block(110, 110, 84)[0])
    print(f"# cracked_block(90,90,64): {n} particles, {RES}x{RES}; grid + neighbour lists "
          f"{setup:.1f} s; {nt} threads")
    rng = np.random.default_rng(0)
    idx = np.sort(rng.choice(n, args.subset, replace=False))
    rows = []
    models = [("AO", AmbientOcclusion()), ("DI 3 bounces, sky", DiffuseInterreflection(3, 0.8))]
    for name, model in models:
        s = DEFAULT_SAMPLES[model.name]
        nb = nbs[model]
        q, qbar = quality(acc, nb, model, idx, s)
        if args.quality_only:
            rows.append([name, s, f"{q:.4f}", f"{qbar:.4f}", "yes" if q <= qbar else "NO"]
                        + ["-"] * 5)
            print(f"  {name} done", file=sys.stderr)
            continue
        sp1, r1 = chunk_rate(acc, nb, model, n, s, max(2, args.chunks // 3), 1)
        spn, rn = chunk_rate(acc, nb, model, n, s, args.chunks, nt)
        rows.append([name, s, f"{q:.4f}", f"{qbar:.4f}", "yes" if q <= qbar else "NO",
                     f"{spn * n:.0f}", f"{spn * n1m:.0f}", f"{r1 / 1e6:.1f}",
                     f"{rn / 1e6 / nt:.1f}", f"{sp1 / spn:.2f}"])
        print(f"  {name} done", file=sys.stderr)
    print(table(["model", "samples", "RMSE", "RMSE 49 iid (bar)", "meets bar", "0.5M s (est.)",
                 "1M s (est.)", "Mrays/s 1T", f"Mrays/s/core {nt}T", "scaling"], rows))
    if args.full_ao:
        model = AmbientOcclusion()
        t = time.perf_counter()
        bake_frame(f, model, RES, DEFAULT_SAMPLES["ao"], 0, accel=acc, progress=True)
        dt = time.perf_counter() - t
        print(f"# full AO bake, {n} particles, {DEFAULT_SAMPLES['ao']} samples: {dt:.0f} s "
              f"(measured end to end, acceleration structures included)")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    print(f"# peak resident memory: {peak:.2f} GiB")


if __name__ == "__main__":
    main()
