"""Experiment: lat-long vs equal-area textures — which represents the light better?

Usage::

    .venv/bin/python bench/bench_parametrization.py [--points 400]

The paper (4.1) notes that "a uniform area mapping may permit fewer samples". luxel gives
every texel the same number of samples whatever its area, so the two maps differ in *where
they spend resolution*: lat-long texels shrink towards the poles, equal-area texels are all
alike. This measures, on particles of a small cracked block:

* reconstruction error: AO at random points of the spheres, estimated point by point with
  4096 brute-force samples (tests/naive.py, independent of the bake), against the bilinear
  lookup (wrap in phi, clamp in theta) of a 16x16 texture baked with 1024 samples per texel;
* noise: per-texel RMSE at 24 samples against the 1024-sample texture.
The baseline in the same run is the lat-long map (ratios equal-area / lat-long).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

sys.path.insert(0, __file__.rsplit("/", 1)[0])
sys.path.insert(0, __file__.rsplit("/", 2)[0])
from _common import commit, machine, table  # noqa: E402

from luxel._sphere import EQUAL_AREA, LATLONG, normal_to_texcoord  # noqa: E402
from luxel.baking import AmbientOcclusion, bake  # noqa: E402
from luxel.scene import examples  # noqa: E402
from tests.naive import ray_spheres  # noqa: E402

RES = 16


def bilinear(tex: np.ndarray, row: float, col: float) -> float:
    """Bilinear lookup at continuous (row, col) texel coordinates: texel centres at +0.5,
    wrap in phi (columns), clamp in theta (rows)."""
    h, w = tex.shape
    y = min(max(row - 0.5, 0.0), h - 1.0)
    x = col - 0.5
    i0 = int(np.floor(y))
    i1 = min(i0 + 1, h - 1)
    fy = y - i0
    j0 = int(np.floor(x))
    fx = x - j0
    j0 %= w
    j1 = (j0 + 1) % w
    return float((1 - fy) * ((1 - fx) * tex[i0, j0] + fx * tex[i0, j1])
                 + fy * ((1 - fx) * tex[i1, j0] + fx * tex[i1, j1]))


def point_ao(c, r, p, n, samples, rng):
    o = c[p] + r[p] * n
    g = rng.normal(size=(samples, 3))
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    d = n + g
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    idx, _ = ray_spheres(np.broadcast_to(o, d.shape), d, c, r, skip=np.full(samples, p))
    return float(np.mean(idx < 0))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=400)
    args = ap.parse_args()
    print(f"# bench_parametrization — commit {commit()}")
    print(f"# machine: {machine()}")
    f = examples.cracked_block(8, 8, 6, seed=1)[0]
    c = f.positions.astype(np.float64)
    r = f.radii.astype(np.float64)
    top = np.flatnonzero(c[:, 2] > c[:, 2].max() - 3.0)  # the top two layers: varied light
    rng = np.random.default_rng(0)
    pts = []
    for _ in range(args.points):
        p = int(rng.choice(top))
        n = rng.normal(size=3)
        pts.append((p, n / np.linalg.norm(n)))
    truth = np.array([point_ao(c, r, p, n, 4096, rng) for p, n in pts])
    rows = []
    base = None
    for name, code in (("latlong", LATLONG), ("equal-area", EQUAL_AREA)):
        hi = bake(f, AmbientOcclusion(), RES, 1024, seed=3, parametrization=name, progress=False).textures
        lo = bake(f, AmbientOcclusion(), RES, 24, seed=4, parametrization=name, progress=False).textures
        rec = np.array([bilinear(hi[p], *normal_to_texcoord(*n, RES, RES, code)) for p, n in pts])
        e_rec = float(np.sqrt(np.mean((rec - truth) ** 2)))
        e_noise = float(np.sqrt(np.mean((lo[top] - hi[top]) ** 2)))
        if base is None:
            base = (e_rec, e_noise)
        rows.append([name, f"{e_rec:.4f}", f"{e_rec / base[0]:.2f}", f"{e_noise:.4f}",
                     f"{e_noise / base[1]:.2f}"])
    print(table(["map", "reconstruction RMSE", "ratio", "noise RMSE at 24 samples", "ratio"], rows))
    print(f"# {args.points} points on the top two layers of cracked_block(8,8,6); truth noise "
          f"~{np.sqrt(np.mean(truth * (1 - truth)) / 4096):.4f}")


if __name__ == "__main__":
    main()
