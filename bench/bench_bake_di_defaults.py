"""Benchmark: diffuse interreflection at the plain defaults of before session 9 (gather 6 + 20,
path 40: the bits of 5ce4a08's defaults) and at today's defaults (counts by overlaps, shrinkage),
interleaved, against the straightforward tracer at 49 samples (bench/_straight.py, once per scene
and light), single-threaded, on the quality suite's scenes and timing runs (bench/_suite.py).

    PYTHONPATH=src python bench/bench_bake_di_defaults.py gapped,mixture [REPS]

Prints per scene, light and estimator: the straightforward seconds, luxel's seconds (the gather's
pre-pass over the whole frame in brackets) and speed-up for old and new (the minimum of REPS runs,
default 2), and new / old (docs/benchmarks.md, "DI's default sampling of session 9").
"""

from __future__ import annotations

import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _straight  # noqa: E402
import _suite  # noqa: E402

from luxel.baking import Recipe, as_prepass, chunk_textures  # noqa: E402
from luxel.config import threads  # noqa: E402
from luxel.scene import examples  # noqa: E402

#: The plain defaults of before session 9.
OLD = {"gather": dict(samples=20, prepass_samples=6), "path": dict(samples=40)}


def luxel_seconds(sb: _suite.SceneBench, r: Recipe) -> tuple[float, float]:
    """(pre-pass seconds over the whole frame, final-pass seconds scaled to the whole frame)."""
    nb = sb._nbs["di"]
    t_pre, prev = 0.0, None
    if r.gathers:
        pre = r.prepass()
        chunk_textures(sb.acc, pre, 0, 1, nb)  # compiled
        t = time.perf_counter()
        prev = as_prepass(chunk_textures(sb.acc, pre, 0, sb.n, nb)[0])
        t_pre = time.perf_counter() - t
    chunk_textures(sb.acc, r, 0, 1, nb, prev)
    t = time.perf_counter()
    for s, e in sb.runs:
        chunk_textures(sb.acc, r, s, e, nb, prev)
    return t_pre, (time.perf_counter() - t) * sb.n / len(sb.timed)


def main() -> None:
    names = sys.argv[1].split(",")
    reps = int(sys.argv[2]) if len(sys.argv) > 2 else 2
    scenes = examples.suite()
    print(f"# {time.strftime('%H:%M')} load {os.getloadavg()[0]:.1f} "
          f"luxel {os.path.dirname(__import__('luxel').__file__)}", flush=True)
    with threads(1):
        for name in names:
            sb = _suite.SceneBench(name, scenes[name][0], 96, 4, 32)
            for light in ("sky", "sun"):
                model = _suite.MODELS[f"DI {light}, gather"][0]
                _straight.textures(sb.grid, sb.timed[:1], _suite.RES, 2, 1, model)  # compiled
                t = time.perf_counter()
                _straight.textures(sb.grid, sb.timed, _suite.RES, _suite.BAR, 1, model)
                t_str = (time.perf_counter() - t) * sb.n / len(sb.timed)
                for est in ("gather", "path"):
                    old = Recipe(model, _suite.RES, estimator=est, **OLD[est])
                    new = Recipe(model, _suite.RES, estimator=est)
                    res: dict[str, list] = {"old": [], "new": []}
                    for _ in range(reps):
                        for k, r in (("old", old), ("new", new)):
                            res[k].append(luxel_seconds(sb, r))
                    po, fo = min(res["old"], key=sum)
                    pn, fn = min(res["new"], key=sum)
                    to, tn = po + fo, pn + fn
                    print(f"{name:11s} DI {light} {est:6s} straight {t_str:7.2f}s | old {to:7.2f}s "
                          f"(pre {po:.2f}) {t_str / to:5.2f}x | new {tn:7.2f}s (pre {pn:.2f}) "
                          f"{t_str / tn:5.2f}x | new/old {to / tn:.2f} | load "
                          f"{os.getloadavg()[0]:.1f}", flush=True)


if __name__ == "__main__":
    main()
