"""Can the bake estimate its own error? A model-based estimate against the suite's measured RMSE.

Usage::

    PYTHONPATH=src .venv/bin/python bench/bench_bake_error.py [--scenes block,gas] [--kappa 0.5]

For AO at the default sampling (per-particle counts by neighbours, texel-space shrinkage
kappa), on each suite scene's quality subset (bench/_suite.py): the plain textures (the same
recipe with ``denoise=0``) are shrunk here by the library's formula (``_denoise``; checked
equal to the library's output), and each texel's squared error estimated by Stein's unbiased
risk estimate of the shrinkage,

    SURE = (f - t)^2 + 2 sigma^2 df/dt - sigma^2,
    df/dt = 1 - (1 - c) g (s^2 - d^2) / (s^2 + d^2)   (c: the texel's own weight in its blur,
                                                      d = t - b, g the shrinkage weight),

with sigma^2 = the noise model of the shrinkage itself, kappa b'(1 - b') / S (the variance
of a texel mean of S samples, a Sobol' set taken as kappa times the independent one). Printed
per scene, over the texels wholly outside other spheres: the estimated RMSE, the RMSE
measured against the straightforward tracer's reference (its own noise taken out), their
ratio; the same for the plain means (SURE = sigma^2). An estimate is honest where the ratio is
near 1 on every scene.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from dataclasses import replace

import numpy as np

sys.path.insert(0, __file__.rsplit("/", 1)[0])
import _suite  # noqa: E402
from _common import commit, machine, table  # noqa: E402

from luxel.baking import AmbientOcclusion, Recipe  # noqa: E402
from luxel.baking.chunks import particle_counts, particle_denoise  # noqa: E402
from luxel.config import threads  # noqa: E402
from luxel.scene import examples  # noqa: E402


a_kappa = 0.5


def shrink_sure(t: np.ndarray, free: np.ndarray, samples: np.ndarray, kappa: np.ndarray):
    """(shrunk (N, h, w), SURE (N, h, w)) of plain textures t (N, h, w), buried texels
    ``free`` (N, h, w) bool, samples (N,) per texel."""
    n, h, w = t.shape
    t = t.astype(np.float64)
    wts = np.zeros_like(t)
    acc = np.zeros_like(t)
    # Buried texels and their 8 neighbours are not shrunk (luxel.baking._denoise).
    near = free.copy()
    for di in (-1, 0, 1):
        rows = np.clip(np.arange(h) + di, 0, h - 1)
        for dj in (-1, 0, 1):
            near |= free[:, rows][:, :, (np.arange(w) + dj) % w]
    keep = ~free
    for di, wi in ((-1, 1), (0, 2), (1, 1)):
        rows = np.clip(np.arange(h) + di, 0, h - 1)
        for dj, wj in ((-1, 1), (0, 2), (1, 1)):
            cols = (np.arange(w) + dj) % w
            m = keep[:, rows][:, :, cols]
            acc += wi * wj * np.where(m, t[:, rows][:, :, cols], 0.0)
            wts += wi * wj * m
    wts = np.maximum(wts, 1e-300)
    b = acc / wts
    c = 4.0 / wts
    pb = np.clip(b, 0.0, 1.0)
    s2 = kappa[:, None, None] * pb * (1 - pb) / samples[:, None, None]
    d = t - b
    g = s2 / (s2 + d * d + 1e-12)
    f = np.where(near, t, t + g * (b - t))
    dfdt = 1.0 - (1.0 - c) * g * (s2 - d * d) / (s2 + d * d + 1e-12)
    dfdt = np.where(near, 1.0, dfdt)
    # sigma^2: the noise model with kappa, also where the texel is not shrunk
    sig2 = a_kappa * pb * (1 - pb) / samples[:, None, None]
    sure = (f - t) ** 2 + 2 * sig2 * dfdt - sig2
    return f, sure, sig2


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default=",".join(examples.SUITE))
    ap.add_argument("--kappa", type=float, default=0.5)
    a = ap.parse_args()
    print(f"# bench_bake_error — {time.strftime('%Y-%m-%d %H:%M')} — commit {commit()}")
    print(f"# machine: {machine()}; load {os.getloadavg()[0]:.1f}")
    scenes = examples.suite()
    rows = []
    for name in a.scenes.split(","):
        sb = _suite.SceneBench(name, scenes[name][0], 96, 4, 32)
        model = AmbientOcclusion()
        mean, var, nref = sb.reference(model)
        clear = sb.clear
        noise = float(np.mean(var[clear])) / nref
        r0 = Recipe(model, _suite.RES, counts="neighbours", denoise=0.0, samples=24)
        nb = sb._nbs["ao"]
        S = np.concatenate([particle_counts(sb.acc, nb, r0, int(p), int(p) + 1) for p in sb.idx])
        K = np.concatenate([particle_denoise(sb.acc, nb, replace(r0, denoise=a.kappa), int(p),
                                             int(p) + 1) for p in sb.idx])
        est, meas, est0, meas0, lib_diff = [], [], [], [], 0.0
        with threads(1):
            for s in _suite.seeds_for(sb):
                t = sb.ours(replace(r0, seed=s), sb.idx)
                lib = sb.ours(replace(r0, seed=s, denoise=a.kappa), sb.idx)
                f, sure, s2 = shrink_sure(t, ~clear, S, K)
                # On particles without buried texels the library's output is this formula.
                whole = clear.all(axis=(1, 2))
                if whole.any():
                    lib_diff = max(lib_diff, float(np.abs(f[whole] - lib[whole]).max()))
                est.append(float(np.mean(sure[clear])))
                meas.append(float(np.mean((lib - mean)[clear] ** 2)) - noise)
                est0.append(float(np.mean(s2[clear])))
                meas0.append(float(np.mean((t - mean)[clear] ** 2)) - noise)
        e, m = math.sqrt(max(np.mean(est), 0)), math.sqrt(max(np.mean(meas), 0))
        e0, m0 = math.sqrt(np.mean(est0)), math.sqrt(max(np.mean(meas0), 0))
        rows.append([name, f"{e:.5f}", f"{m:.5f}", f"{e / m:.2f}", f"{e0:.5f}", f"{m0:.5f}",
                     f"{e0 / m0:.2f}", f"{lib_diff:.1e}"])
        print("  " + " | ".join(rows[-1]), file=sys.stderr, flush=True)
    print(table(["scene", "estimated RMSE, shrunk", "measured", "ratio", "estimated, plain",
                 "measured, plain", "ratio", "max |formula - library|"], rows))
    print(f"# load at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
