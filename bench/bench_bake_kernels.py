"""Benchmark: the bake's chunk kernels alone, for before/after comparisons on a shared machine.

Usage (one process per code version, alternated; compare the minima)::

    PYTHONPATH=src python bench/bench_bake_kernels.py [--block 50,50,40] [--particles 1024] [--repeat 3]

Scene ``cracked_block(50, 50, 40)`` (96,990 particles), 16x16 textures, default samples,
**one thread** (a busy shared machine makes the 2-thread figures meaningless). Per recipe
(AO; the gather's final pass, fed a random float16 pre-pass: its cost does not depend on the
values; the path tracer, which is also what the gather's pre-pass runs): the seconds of
``chunk_textures`` over ``--particles`` particles taken at 4 places spread through the block,
the minimum over ``--repeat`` runs (the minimum is the least disturbed by other processes).
Works with luxel 0.2 (``luxel.bake``, ``_check``) and 0.3 (``luxel.baking``, ``Recipe``).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import luxel
from luxel import accel
from luxel.config import threads
from luxel.scene import examples

try:  # 0.3
    from luxel.baking import (AmbientOcclusion, DiffuseInterreflection, Recipe, as_prepass,
                              neighbours_for, recipe_chunk)

    def recipe(model, estimator=None):
        return Recipe(model, 16, estimator=estimator)
except ImportError:  # 0.2
    from luxel.bake import (AmbientOcclusion, DiffuseInterreflection, _check,  # type: ignore
                            as_prepass, neighbours_for, recipe_chunk)

    def recipe(model, estimator=None):
        return _check(model, 16, None, 0, "latlong", "sobol", estimator)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--block", default="50,50,40")
    ap.add_argument("--particles", type=int, default=1024)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    f = examples.cracked_block(*(int(x) for x in a.block.split(",")))[0]
    n = len(f)
    acc = accel.build(f)
    rows = [("AO 22", recipe(AmbientOcclusion())),
            ("DI gather final 20", recipe(DiffuseInterreflection(3, 0.8))),
            ("DI path 40", recipe(DiffuseInterreflection(3, 0.8), "path"))]
    prev = as_prepass(np.random.default_rng(0).random((n, 16, 16)).astype(np.float32))
    m = a.particles // 4
    starts = np.linspace(0, n - m, 4).astype(int)
    out = []
    with threads(1):
        for name, r in rows:
            nb = neighbours_for(acc, r.model)
            p = prev if r.gathers else None
            recipe_chunk(acc, r, 0, 4, nb, p)  # compiled / loaded
            best = np.inf
            for _ in range(a.repeat):
                t = time.perf_counter()
                for s in starts:
                    recipe_chunk(acc, r, int(s), int(s) + m, nb, p)
                best = min(best, time.perf_counter() - t)
            out.append(f"{name}: {best:.3f} s")
    print(f"luxel {luxel.__version__}: " + "; ".join(out), flush=True)


if __name__ == "__main__":
    main()
