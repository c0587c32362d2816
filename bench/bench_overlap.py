"""Overlapping spheres against Mitsuba 3: luxel's baked T at visible points near contacts.

For each scene of tests/data/overlap_refs.npz (made by tests/make_overlap_refs.py: Mitsuba 3,
4096 samples per point, at the pixel centres of three cameras), bake with luxel (resolution,
samples and estimator as given), look T up bilinearly at each point's exact position with the
renderer's lookup (``luxel.rendering.plt.lookup``), and print the bias (mean of luxel - truth)
and the mean absolute error, *near* (within 0.15 radii of another sphere) and *far*.

    PYTHONPATH=src python bench/bench_overlap.py                       # res 16, 256 samples
    PYTHONPATH=src python bench/bench_overlap.py --samples default     # the default counts
    PYTHONPATH=src python bench/bench_overlap.py --scenes pair --models ao --seeds 3
    PYTHONPATH=src python bench/bench_overlap.py --speed     # bake seconds, overlapping lattice

``--speed`` times the bake (one thread, default samples, CPU seconds, the minimum of 3 runs)
of a 10x10x8 lattice of unit spheres at spacing 1.8 (jitter +-0.05: every sphere overlaps its 6
neighbours), the same lattice at spacing 2.1 (no overlaps) and ``cracked_block(12, 12, 10)``
(1440 spheres, neighbours overlapping by up to 0.08), for AO and the DI gather: run it with the
old and the new code alternately (it needs only ``luxel.bake``) and compare.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REFS = os.path.join(HERE, "..", "tests", "data", "overlap_refs.npz")

#: (label, model factory, estimator) of the compared bakes.
MODELS = {
    "ao": ("AO", lambda lx: lx.AmbientOcclusion(), None),
    "di2": ("DI 2b gather", lambda lx: lx.DiffuseInterreflection(2, 0.8), "gather"),
    "di2p": ("DI 2b path", lambda lx: lx.DiffuseInterreflection(2, 0.8), "path"),
    "di2sun": ("DI 2b+sun gather", lambda lx: lx.DiffuseInterreflection(
        2, 0.8, sun=lx.Sun((0.3, -0.4, 0.87), 2.0)), "gather"),
    "di2sunp": ("DI 2b+sun path", lambda lx: lx.DiffuseInterreflection(
        2, 0.8, sun=lx.Sun((0.3, -0.4, 0.87), 2.0)), "path"),
}
REF_KEY = {"ao": "ao", "di2": "di2", "di2p": "di2", "di2sun": "di2sun", "di2sunp": "di2sun"}


def load_refs(path: str = REFS) -> dict[str, dict[str, np.ndarray]]:
    """{scene: {field: array}} from the reference file."""
    z = np.load(path)
    out: dict[str, dict[str, np.ndarray]] = {}
    for k in z.files:
        s, f = k.split("/", 1)
        out.setdefault(s, {})[f] = z[k]
    return out


def compare(lx, ref: dict[str, np.ndarray], model_key: str, resolution: int,
            samples: int | None, seed: int, ao_estimator: str | None = None) -> dict[str, float]:
    """Bake ref's scene and compare at its points: bias and MAE near and far."""
    from luxel.rendering.plt import lookup

    _, make, est = MODELS[model_key]
    scene = lx.Scene(lx.Frame(ref["centers"].astype(np.float32), ref["radii"].astype(np.float32)))
    if ao_estimator is not None and model_key == "ao":
        from luxel.baking import Recipe

        plts = lx.bake(scene, Recipe(make(lx), resolution, samples, seed=seed,
                                     ao_estimator=ao_estimator), progress=False)
    else:
        plts = lx.bake(scene, make(lx), resolution=resolution, samples=samples, estimator=est,
                       seed=seed, progress=False)
    c = ref["centers"][ref["i"]]
    t = lookup(plts, ref["i"], ref["p"] - c)
    err = t - ref[REF_KEY[model_key]]
    near = ref["near"]
    return {"near_bias": float(err[near].mean()), "near_mae": float(np.abs(err[near]).mean()),
            "far_bias": float(err[~near].mean()), "far_mae": float(np.abs(err[~near]).mean()),
            "n_near": int(near.sum()), "n_far": int((~near).sum())}


def speed() -> None:
    import luxel as lx
    from luxel.config import threads
    from luxel.scene import examples

    rng = np.random.default_rng(13)
    g = np.stack(np.meshgrid(*[np.arange(k) for k in (10, 10, 8)], indexing="ij"), -1)
    g = g.reshape(-1, 3).astype(np.float64)
    jit = rng.uniform(-0.05, 0.05, g.shape)
    scenes = [(f"lattice {sp}", lx.Frame((g * sp + jit).astype(np.float32),
                                         np.ones(len(g), np.float32))) for sp in (1.8, 2.1)]
    scenes.append(("cracked_block(12,12,10)", examples.cracked_block(12, 12, 10)[0]))
    out = []
    for label, f in scenes:
        for name, m in (("AO", lx.AmbientOcclusion()), ("DI gather", lx.DiffuseInterreflection(3, 0.8))):
            with threads(1):
                lx.bake(f, m, resolution=16, progress=False)  # compiled / loaded
                best = np.inf
                for _ in range(3):
                    # CPU time of the one thread: far steadier than wall time on a busy machine.
                    t = time.process_time()
                    lx.bake(f, m, resolution=16, progress=False)
                    best = min(best, time.process_time() - t)
            out.append(f"{label} {name}: {best:.3f}")
    print(f"luxel {lx.__version__} ({os.path.dirname(lx.__file__)}), load "
          f"{os.getloadavg()[0]:.2f}, CPU s: " + "; ".join(out), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--res", type=int, default=16)
    ap.add_argument("--samples", default="256", help="samples per texel, or 'default'")
    ap.add_argument("--scenes", default="pair,lattice,deep,octane")
    ap.add_argument("--models", default=",".join(MODELS))
    ap.add_argument("--seeds", type=int, default=1, help="bakes per cell (seeds 0..n-1), averaged")
    ap.add_argument("--refs", default=REFS)
    ap.add_argument("--ao-estimator", default=None,
                    help="AO's estimator, 'rays' or 'split' (default: the recipe's default)")
    ap.add_argument("--speed", action="store_true", help="bake timings instead (see above)")
    a = ap.parse_args()
    if a.speed:
        return speed()
    import luxel as lx

    refs = load_refs(a.refs)
    samples = None if a.samples == "default" else int(a.samples)
    print(f"# luxel {lx.__version__} from {os.path.dirname(lx.__file__)}; res {a.res}, samples "
          f"{a.samples}, {a.seeds} seed(s), AO estimator "
          f"{a.ao_estimator or 'default'}; load {os.getloadavg()[0]:.2f}")
    print("| scene | model | bias near | MAE near | bias far | MAE far | s |")
    print("|---|---|---|---|---|---|---|")
    for s in a.scenes.split(","):
        for m in a.models.split(","):
            t0 = time.perf_counter()
            rs = [compare(lx, refs[s], m, a.res, samples, seed, a.ao_estimator)
                  for seed in range(a.seeds)]
            r = {k: float(np.mean([x[k] for x in rs])) for k in rs[0]}
            print(f"| {s} | {MODELS[m][0]} | {r['near_bias']:+.4f} | {r['near_mae']:.4f} | "
                  f"{r['far_bias']:+.4f} | {r['far_mae']:.4f} | {time.perf_counter() - t0:.1f} |",
                  flush=True)


if __name__ == "__main__":
    sys.exit(main())
