"""Benchmark: the bake — speed and quality of AO and DI textures on the paper's scale.

Usage::

    .venv/bin/python bench/bench_bake.py [--full-ao] [--chunks 12] [--subset 150]
    .venv/bin/python bench/bench_bake.py --suite [--scenes gas,pair] [--no-timing]
        [--sweep "AO=20,22,24;DI sky, path=36,40;DI sky, gather=6+20,8+20"]

``--suite``: the quality suite (``luxel.scene.examples.suite()``, bench/_suite.py): for every
scene and each of AO, DI (3 bounces, albedo 0.8) under the sky and with a sun, both
estimators, the RMSE at the default counts (or the ``--sweep`` counts) against the bar of 49
independent samples per texel, both measured against the straightforward tracer
(bench/_straight.py) at many samples, and the time of the bake against that tracer's at 49
samples (single-threaded, interleaved). References are cached under
~/.cache/luxel/bench-suite (keyed by scene, subset, model and tracer source).

Scene ``cracked_block(90, 90, 64)`` (~0.5M particles, the size of the paper's Bullet data
set), 16x16 textures, default sample counts.

* Quality: on a random subset of particles, the RMSE of the textures against a reference
  path-traced with 1024 samples per texel (another seed), next to the RMSE of 49 independent
  uniformly random samples per texel (``sampler="random"``, the bar to meet); each the mean
  over three seeds. DI rows: the default estimator (the gather: its pre-pass is baked over the
  whole frame for each seed, then the final pass on the subset) and the path tracer.
* Speed: a full-frame time is measured on ``--chunks`` chunks of 4096 particles spread
  evenly through the block (interior, faces and crack in proportion) and scaled to the whole
  frame; the gather's pre-pass is timed on the whole frame (it is needed whole anyway) and
  its final pass on the chunks. ``--full-ao`` also bakes the whole frame with AO end to end.
  Rays per second per core, the 1 -> 2 thread scaling and the peak resident memory are
  reported; the ~1M block (110, 110, 84) is extrapolated the same way.
"""

from __future__ import annotations

import argparse
import math
import resource
import sys
import time

import numpy as np

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from _common import commit, machine, table  # noqa: E402

from luxel import accel  # noqa: E402
from luxel.baking import (AmbientOcclusion, DiffuseInterreflection, Recipe,  # noqa: E402
                          as_prepass, bake_chunk, bake_frame, chunk_textures,
                          gather_chunk_textures, neighbours_for)
from luxel.config import max_threads, threads  # noqa: E402
from luxel.scene import examples  # noqa: E402

RES = 16


def subset_textures(acc, nb, model, idx, samples, seed, sampler="sobol"):
    return np.concatenate([bake_chunk(acc, model, int(p), int(p) + 1, RES, samples, seed,
                                      "latlong", sampler, nb)[0] for p in idx])


def prepass(acc, nb, recipe, n, chunk=4096):
    """The gather's pre-pass over the whole frame (as the bake reads it) and its seconds."""
    pre = recipe.prepass()
    prev = np.empty((n, RES, RES), np.float32)
    t = time.perf_counter()
    for s in range(0, n, chunk):
        prev[s:s + chunk] = as_prepass(chunk_textures(acc, pre, s, min(n, s + chunk), nb)[0])
    return prev, time.perf_counter() - t


def gather_subset(acc, nb, recipe, idx, prev):
    return np.concatenate([gather_chunk_textures(acc, recipe.model, int(p), int(p) + 1, RES,
                                                 recipe.samples, recipe.seed, prev,
                                                 neighbours=nb)[0] for p in idx])


def quality(acc, nb, model, idx, estimator=None, seeds=(1, 2, 3), samples=None):
    """(RMSE of ours, RMSE of the 49-iid bar, pre-pass seconds or None, the last pre-pass),
    RMSEs the mean over ``seeds``: a bar estimated from one draw on a few hundred particles
    moves by ~10% with the draw (docs/baking.md)."""
    ref = subset_textures(acc, nb, model, idx, 1024, 7777)
    rmse = lambda t: float(np.sqrt(np.mean((t - ref) ** 2)))  # noqa: E731
    ours, t_pre, prev = [], [], None
    for s in seeds:
        r = Recipe(model, RES, samples, estimator, seed=s)
        if r.gathers:
            prev, dt = prepass(acc, nb, r, len(acc.radii))
            t_pre.append(dt)
            ours.append(rmse(gather_subset(acc, nb, r, idx, prev)))
        else:
            ours.append(rmse(subset_textures(acc, nb, model, idx, r.samples, s)))
    bar = [rmse(subset_textures(acc, nb, model, idx, 49, s, "random")) for s in seeds]
    return float(np.mean(ours)), float(np.mean(bar)), (min(t_pre) if t_pre else None), prev


def chunk_rate(acc, nb, recipe, n, nchunks, nthreads, prev=None, chunk=4096):
    """(seconds per particle, rays per second) of the recipe's final pass over nchunks
    evenly spread chunks."""
    starts = np.linspace(0, n - chunk, nchunks).astype(int)
    chunk_textures(acc, recipe, 0, 8, nb, prev)  # compiled
    rays = 0
    with threads(nthreads):
        t = time.perf_counter()
        for s in starts:
            _, r = chunk_textures(acc, recipe, int(s), int(s) + chunk, nb, prev)
            rays += r
        dt = time.perf_counter() - t
    return dt / (nchunks * chunk), rays / dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--chunks", type=int, default=12)
    ap.add_argument("--subset", type=int, default=300)
    ap.add_argument("--full-ao", action="store_true")
    ap.add_argument("--quality-only", action="store_true", help="skip the speed measurements")
    ap.add_argument("--di-only", action="store_true", help="skip the AO row")
    ap.add_argument("--speed-only", action="store_true",
                    help="skip the quality measurements (one pre-pass for the gather's rates)")
    ap.add_argument("--block", default="90,90,64", help="cracked_block dimensions (smoke runs)")
    ap.add_argument("--ao-sweep", default=None,
                    help="only the AO quality at these sample counts (comma separated)")
    ap.add_argument("--suite", action="store_true", help="the quality suite (see above)")
    ap.add_argument("--scenes", default=None, help="--suite: these scenes only (comma separated)")
    ap.add_argument("--rows", default=None,
                    help="--suite: these models only (';' separated, e.g. 'AO;DI sky, path')")
    ap.add_argument("--sweep", default=None,
                    help="--suite: 'ROW=COUNTS;...', counts comma separated, 'P+F' for the gather, "
                    "'S:RULE:KAPPA' for AO's count rule and shrinkage (e.g. 24:neighbours:0.5)")
    ap.add_argument("--no-timing", action="store_true", help="--suite: quality only")
    ap.add_argument("--no-quality", action="store_true", help="--suite: timing only")
    ap.add_argument("--suite-subset", type=int, default=96,
                    help="--suite: particles per scene in the quality subset")
    args = ap.parse_args()
    nt = max_threads()
    print(f"# bench_bake — {time.strftime('%Y-%m-%d %H:%M')} — commit {commit()}")
    print(f"# machine: {machine()}")
    if args.suite:
        suite_main(args)
        return
    dims = tuple(int(x) for x in args.block.split(","))
    f = examples.cracked_block(*dims)[0]
    n = len(f)
    t = time.perf_counter()
    acc = accel.build(f)
    nbs = {m: neighbours_for(acc, m) for m in (AmbientOcclusion(), DiffuseInterreflection())}
    setup = time.perf_counter() - t
    n1m = len(examples.cracked_block(110, 110, 84)[0])
    print(f"# cracked_block{dims}: {n} particles, {RES}x{RES}; grid + neighbour lists "
          f"{setup:.1f} s; {nt} threads")
    rng = np.random.default_rng(0)
    idx = np.sort(rng.choice(n, args.subset, replace=False))
    if args.ao_sweep:
        rows = []
        for smp in (int(x) for x in args.ao_sweep.split(",")):
            q, qbar, _, _ = quality(acc, nbs[AmbientOcclusion()], AmbientOcclusion(), idx,
                                    samples=smp)
            rows.append(["AO", smp, f"{q:.4f}", f"{qbar:.4f}", "yes" if q <= qbar else "NO"])
        print(table(["model", "samples", "RMSE", "RMSE 49 iid (bar)", "meets bar"], rows))
        return
    rows = []
    models = [("AO", AmbientOcclusion(), None),
              ("DI 3 bounces, sky (gather)", DiffuseInterreflection(3, 0.8), "gather"),
              ("DI 3 bounces, sky (path)", DiffuseInterreflection(3, 0.8), "path")]
    for name, model, est in models:
        if args.di_only and model.name == "ao":
            continue
        r = Recipe(model, RES, estimator=est)
        s = f"{r.prepass_samples} + {r.samples}" if r.gathers else str(r.samples)
        nb = nbs[model]
        if args.speed_only:
            q = qbar = math.nan
            prev, t_pre = prepass(acc, nb, r, n) if r.gathers else (None, None)
        else:
            q, qbar, t_pre, prev = quality(acc, nb, model, idx, est)
        if args.quality_only:
            rows.append([name, s, f"{q:.4f}", f"{qbar:.4f}", "yes" if q <= qbar else "NO"]
                        + ["-"] * 5)
            print(f"  {name} done", file=sys.stderr)
            continue
        sp1, r1 = chunk_rate(acc, nb, r, n, max(2, args.chunks // 3), 1, prev)
        spn, rn = chunk_rate(acc, nb, r, n, args.chunks, nt, prev)
        t05 = spn * n + (t_pre or 0.0)
        t1m = spn * n1m + (t_pre or 0.0) * n1m / n
        meets = "-" if args.speed_only else ("yes" if q <= qbar else "NO")
        rows.append([name, s, f"{q:.4f}", f"{qbar:.4f}", meets,
                     f"{t05:.0f}" + (f" ({t_pre:.0f} pre-pass)" if t_pre else ""),
                     f"{t1m:.0f}", f"{r1 / 1e6:.1f}", f"{rn / 1e6 / nt:.1f}", f"{sp1 / spn:.2f}"])
        print(f"  {name} done", file=sys.stderr)
    print(table(["model", "samples", "RMSE", "RMSE 49 iid (bar)", "meets bar", "0.5M s (est.)",
                 "1M s (est.)", "Mrays/s 1T", f"Mrays/s/core {nt}T", "scaling"], rows))
    if not args.quality_only:
        print("# Mrays/s: the final pass's (the gather's pre-pass is timed on the whole frame "
              f"at {nt} threads; the 1M estimate scales it by particle count)")
    if args.full_ao:
        model = AmbientOcclusion()
        t = time.perf_counter()
        bake_frame(f, model, RES, None, 0, accel=acc, progress=True)
        dt = time.perf_counter() - t
        print(f"# full AO bake, {n} particles, default samples: {dt:.0f} s "
              f"(measured end to end, acceleration structures included)")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    print(f"# peak resident memory: {peak:.2f} GiB")


def suite_main(args) -> None:
    """``--suite``: one table row per scene, model and sample count (bench/_suite.py)."""
    import os

    import _suite

    names = args.scenes.split(",") if args.scenes else list(examples.SUITE)
    rows = args.rows.split(";") if args.rows else list(_suite.MODELS)
    counts: dict[str, list[tuple]] = {}
    if args.sweep:
        for part in args.sweep.split(";"):
            row, vals = part.split("=")
            counts[row.strip()] = [_suite.parse_count(v) for v in vals.split(",")]
        rows = [r for r in rows if r in counts]
    print(f"# suite: {', '.join(names)}; subset {args.suite_subset} particles per scene, "
          f"references {_suite.N_REF} samples, 3-16 seeds (more on small scenes), single-threaded; "
          f"load {os.getloadavg()[0]:.1f}")
    head = ["scene", "N", "model", "samples", "RMSE", "bar (49 iid)", "RMSE / bar", "meets",
            "RMSE / bar, unburied texels"]
    if not args.no_timing:
        head += ["luxel s", "straightforward s (49)", "speed-up"]
    out = []
    scenes = examples.suite()
    for name in names:
        t = time.perf_counter()
        frame = scenes[name][0]
        sb = _suite.SceneBench(name, frame, args.suite_subset, 4, 32)
        lines = _suite.run_scene(sb, rows, counts, not args.no_timing,
                                 quality=not args.no_quality)
        out += lines
        for line in lines:
            print("  " + " | ".join(str(x) for x in line), file=sys.stderr, flush=True)
        print(f"  {name}: {time.perf_counter() - t:.0f} s, load {os.getloadavg()[0]:.1f}",
              file=sys.stderr, flush=True)
    print(table(head, out))
    print(f"# load at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
