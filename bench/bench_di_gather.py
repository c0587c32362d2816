"""Experiment: diffuse interreflection as a texture-space gather over a (B-1)-bounce bake.

Usage::

    .venv/bin/python bench/bench_di_gather.py [--block 90,90,64] [--pass1 8] [--pass2 24,32]

The sample-count sweep behind the gather estimator's defaults (``luxel.bake``'s
``estimator="gather"``; it began here as a prototype). The path tracer follows every sample
to ``bounces`` reflections (~3.5 rays per sample at 3 bounces). With T_k the k-bounce texture
(T = E / (pi L_sky)), the B-bounce irradiance obeys

    T_B(x) = sky(x) + albedo * E_w[ T_{B-1}(y(x, w)) ]

(y: the first point hit from x along the cosine-weighted direction w; sky(x): the escaping
fraction), so B bounces can be had from *one* nearest-hit ray per sample plus a bilinear
lookup in a (B-1)-bounce bake made first, with far fewer samples (pass 1, the pre-pass). The
lookup is the renderer's (``_sphere.bilinear_taps``); its bias is the 16x16 interpolation of
T_{B-1} at y. (Here pass 1 takes a fixed seed and pass 2 three seeds; the bake derives the
pre-pass seed from its own.)

Prints, on a random subset of 300 particles of ``cracked_block(*block)`` and against the
same 1024-sample path-traced reference as bench_bake.py (another seed): the RMSE of the
49-iid bar, of the path tracer at 40 samples, and of the gather for each (pass-1, pass-2)
sample count (mean of 3 pass-2 seeds); then the time of each part on 8 chunks of 512
particles spread through the 0.5M block, scaled to the frame. Sky only, 3 bounces
(``--bounces``), albedo 0.8, 16x16, 2 threads; ``--sun`` adds a directional light (then the
lookup also carries the sun-lit part of T_{B-1}, with its shadow edges blurred by the 16x16
texels).
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from _common import commit, machine, table  # noqa: E402

import luxel  # noqa: E402
from luxel import accel  # noqa: E402
from luxel.baking import (DiffuseInterreflection, as_prepass, bake_chunk,  # noqa: E402
                        gather_chunk_textures, neighbours_for)
from luxel.scene import examples  # noqa: E402

RES = 16
BOUNCES = 3
ALBEDO = 0.8


def run_gather(acc, nb, idx, samples, seed, t_prev, model):
    """Final-pass textures of particles ``idx`` (the library kernel, one particle at a time)
    and the rays traced."""
    outs, rays = [], 0
    for p in idx:
        t, r = gather_chunk_textures(acc, model, int(p), int(p) + 1, RES, samples, seed, t_prev,
                                     neighbours=nb)
        outs.append(t)
        rays += r
    return np.concatenate(outs), rays


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--block", default="90,90,64")
    ap.add_argument("--pass1", default="8", help="pass-1 sample counts, comma separated")
    ap.add_argument("--pass2", default="24,32", help="pass-2 sample counts, comma separated")
    ap.add_argument("--sun", default=None, help="X,Y,Z:E — add a sun (as luxel bake --sun)")
    ap.add_argument("--no-timing", action="store_true")
    ap.add_argument("--bounces", type=int, default=BOUNCES, help="bounces (>= 1; default 3)")
    a = ap.parse_args()
    dims = tuple(int(x) for x in a.block.split(","))
    f = examples.cracked_block(*dims)[0]
    n = len(f)
    acc = accel.build(f)
    sun = None
    if a.sun:
        d, e = a.sun.split(":")
        sun = luxel.Sun(tuple(float(x) for x in d.split(",")), float(e))
    bounces = a.bounces
    full = DiffuseInterreflection(bounces=bounces, albedo=ALBEDO, sun=sun)
    prev = DiffuseInterreflection(bounces=bounces - 1, albedo=ALBEDO, sun=sun)
    nb = neighbours_for(acc, full)
    print(f"# bench_di_gather — {time.strftime('%Y-%m-%d')} — commit {commit()}")
    print(f"# machine: {machine()}; cracked_block{dims}, {n} particles, DI {bounces} bounces, "
          f"albedo {ALBEDO}, sky{' + ' + str(sun) if sun else ' only'}, {RES}x{RES}, "
          f"{luxel.config.get_threads()} threads")
    idx = np.sort(np.random.default_rng(5).choice(n, 300, replace=False))

    def subset(model, samples, seed, sampler="sobol"):
        return np.concatenate([bake_chunk(acc, model, int(p), int(p) + 1, RES, samples, seed,
                                          "latlong", sampler, nb)[0] for p in idx])

    ref = subset(full, 1024, 7777)

    def rmse(t):
        return float(np.sqrt(np.mean((t - ref) ** 2)))

    rows = [["49 iid samples per texel (the bar)", "-", "-",
             f"{np.mean([rmse(subset(full, 49, s, 'random')) for s in (1, 2, 3)]):.5f}"],
            ["path traced, 40 samples (luxel.bake)", "-", "-",
             f"{np.mean([rmse(subset(full, 40, s)) for s in (1, 2, 3)]):.5f}"]]
    for s1 in (int(x) for x in a.pass1.split(",")):
        t0 = time.perf_counter()
        t_prev = as_prepass(luxel.bake(f, prev, resolution=RES, samples=s1, seed=11,
                                       estimator="path", progress=False).textures)
        t1 = time.perf_counter() - t0
        for s2 in (int(x) for x in a.pass2.split(",")):
            e = [rmse(run_gather(acc, nb, idx, s2, s, t_prev, full)[0]) for s in (1, 2, 3)]
            rows.append([f"gather (pass 1 took {t1:.0f} s for all {n})", str(s1), str(s2),
                         f"{np.mean(e):.5f}"])
    print(table(["estimator", "pass-1 samples", "pass-2 samples", "RMSE vs reference"], rows))
    if a.no_timing:
        return

    big = examples.cracked_block(90, 90, 64)[0]
    nbig = len(big)
    acc = accel.build(big)
    nb = neighbours_for(acc, full)
    ch = 512
    starts = np.linspace(0, nbig - ch, 8).astype(int)
    t_prev = np.full((nbig, RES, RES), 0.5, np.float32)  # cost does not depend on the values

    def pt(model, samples):
        return sum(bake_chunk(acc, model, int(s), int(s) + ch, RES, samples, 0,
                              neighbours=nb)[1] for s in starts)

    def ga(samples):
        return sum(gather_chunk_textures(acc, full, int(s), int(s) + ch, RES, samples, 1, t_prev,
                                         neighbours=nb)[1] for s in starts)

    pt(full, 2)
    ga(2)
    texels = 8 * ch * RES * RES
    rows = []
    jobs = [(f"path traced, {bounces} bounces, 40 samples", lambda: pt(full, 40))]
    jobs += [(f"pass 1: {bounces - 1} bounces, {s1} samples", lambda s1=s1: pt(prev, s1))
             for s1 in (int(x) for x in a.pass1.split(","))]
    jobs += [(f"pass 2: 1 ray, {s2} samples", lambda s2=s2: ga(s2))
             for s2 in (int(x) for x in a.pass2.split(","))]
    for name, fn in jobs:
        best = math.inf
        for _ in range(2):
            t0 = time.perf_counter()
            rays = fn()
            best = min(best, time.perf_counter() - t0)
        rows.append([name, f"{rays / texels:.1f}", f"{best:.2f}", f"{best * nbig / (8 * ch):.0f}"])
    print(f"\n# time on 8 chunks of {ch} particles of cracked_block(90, 90, 64), best of 2")
    print(table(["part", "rays per texel", "s", "0.5M frame, s (scaled)"], rows))


if __name__ == "__main__":
    main()
