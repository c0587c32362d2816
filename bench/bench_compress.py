"""Rate-distortion benchmark of luxel.compress: cull, VQ (exact PNN on a subset, fast on
the full set), PCA; prints a Markdown table and writes docs/compress_rd.png.

    python bench/bench_compress.py [--n 500000] [--textures PATH.npy] [--subset 20000]
    python bench/bench_compress.py --store OUT.zarr [--frame 0]
    python bench/bench_compress.py --suite [NAMES | all] [--n 20000] [--out rows.jsonl]
    python bench/bench_compress.py --table rows.jsonl
    python bench/bench_compress.py --scale 100000,200000 --input dense-di-low [--profile]

--suite: every target of issue 19 per input of luxel.compress.suite (real bakes of seeded
scenes, cached under bench/.cache/suite): the exact PNN's time (<= 120 s at 20k; one run
to the largest ratio gives the codebooks of all ratios, quantization.exact_ladder, and
bounds the 4:1 run's time; --exact4 times 4:1 alone too), fast / exact MSE at each ratio
(<= 1.05), fast VQ times (wall and CPU), PCA 8 time; with --out one JSON line per input
is appended, so that the suite can run in several short holds of the benchmark lock, and
--table prints the per-input table of such a file. --scale: fast VQ 4:1 and PCA 8
of N all-distinct textures drawn from one input with N(0, 0.01) noise (suite.enlarge),
each size in a fresh process (its peak RSS); --profile adds the CPU and wall time of the
fast VQ's stages (partition, cell distances, cell PNNs) and the cells' sizes per level.

Textures are luxel.compress.synthetic unless --textures gives an (N, res, res) float
array of T values, or --store a luxel store with baked PLTs (Store.plts(frame): the T
values as stored, after their uint8/float16 encoding). VQ codebooks are stored as uint8
(as raw textures are). Nothing is written into the store.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import best_of, commit, machine, table  # noqa: E402

from luxel.compress import cull, pca, synthetic, vq  # noqa: E402
from luxel.config import get_threads  # noqa: E402


def row(name, m, extra=""):
    return [name, f"{m.bytes_per_particle:.2f}", f"{m.ratio:.1f}", f"{m.psnr:.2f}",
            f"{m.max_abs_error:.3f}", f"{m.encode_s:.2f}", f"{m.decode_s:.3f}", extra]


SUITE_DEFAULT = ("dense-ao-default", "dense-di-low", "gaps-ao-low", "gas-di-low",
                 "twosize-di-low", "clusters-ao-default", "gaps-sun-low", "gas-sun-default",
                 "dense-di-default", "clusters-di-low", "twosize-sun-default",
                 "overlap-di-low", "overlap-ao-default")


def suite_bench(names, n, subset, ratios, exact4=False, out=None) -> None:
    """One row per input: printed, and appended as a JSON line to ``out`` (so that the
    suite can run in several short holds of the benchmark lock; --table prints them)."""
    import json

    from luxel.compress import suite
    from luxel.compress.quantization import exact_ladder

    print(f"# bench_compress --suite: {machine()}; {get_threads()} threads; commit "
          f"{commit()}; {time.strftime('%Y-%m-%d %H:%M')}; load {os.getloadavg()[0]:.1f}\n",
          flush=True)
    for name in names:
        t0 = time.perf_counter()
        t = suite.cached(name, n)
        bake_s = time.perf_counter() - t0
        sub = t[np.random.default_rng(1).permutation(len(t))[:min(subset, len(t))]]
        f = sub.reshape(len(sub), -1)
        black = float((f == 0).all(1).mean())
        distinct = len(np.unique(f, axis=0))
        ok = [r for r in ratios if round(len(sub) / r) <= distinct]
        l0 = os.getloadavg()[0]
        # one exact PNN run to the largest ratio gives every ratio (exact_ladder); it is
        # an exact PNN of all the subset's textures, so its time bounds the 4:1 run's
        c0 = time.process_time()
        lad = exact_ladder(sub, ok) if ok else []
        lad_cpu = time.process_time() - c0
        e4 = vq(sub, ratio=4) if (exact4 and 4 in ok) else None
        q, fs, fc = {}, {}, {}
        for r, e in zip(ok, lad):
            c0 = time.process_time()
            fv = vq(sub, ratio=r, method="fast")
            fc[r] = time.process_time() - c0
            fs[r] = fv.metrics.encode_s
            q[r] = fv.metrics.mse / e.metrics.mse if e.metrics.mse > 0 else 1.0
        p = pca(sub, k=8)
        rec = {"input": name, "N": len(sub), "black": black, "distinct": distinct / len(sub),
               "exact_s": lad[0].metrics.encode_s if lad else None,
               "exact_cpu_s": lad_cpu if lad else None,
               "exact4_s": e4.metrics.encode_s if e4 else None,
               "fast_over_exact": {f"{r:g}": q[r] for r in q},
               "fast_s": {f"{r:g}": fs[r] for r in fs}, "fast_cpu_s": {f"{r:g}": fc[r] for r in fc},
               "pca8_s": p.metrics.encode_s, "load": [l0, os.getloadavg()[0]],
               "commit": commit(), "when": time.strftime("%Y-%m-%d %H:%M:%S"),
               "bake_or_read_s": bake_s}
        print(f"  {name}: " + json.dumps(rec), flush=True)
        if out is not None:
            with open(out, "a") as fh:
                fh.write(json.dumps(rec) + "\n")


def suite_table(path, ratios) -> None:
    """The per-input tables of the JSON lines ``path`` (the last row of each input)."""
    import json

    recs = {}
    for line in Path(path).read_text().splitlines():
        if line.strip():
            r = json.loads(line)
            recs[r["input"]] = r
    hdr = (["input", "N", "black", "distinct", "exact ladder s", "(CPU s)"]
           + [f"fast/exact {r:g}:1" for r in ratios]
           + ["fast 4:1 s", "(CPU s)", "fast all ratios CPU s", "PCA 8 s", "load", "commit"])
    rows = []
    worst = (0.0, "")
    for name in sorted(recs):
        r = recs[name]
        qs = r["fast_over_exact"]
        for k, v in qs.items():
            if v > worst[0]:
                worst = (v, f"{name} {k}:1")
        rows.append([name, r["N"], f"{r['black']:.0%}", f"{r['distinct']:.0%}",
                     f"{r['exact_s']:.1f}" if r["exact_s"] else "-",
                     f"{r['exact_cpu_s']:.1f}" if r["exact_cpu_s"] else "-"]
                    + [f"{qs[f'{x:g}']:.4f}" if f"{x:g}" in qs else "n/a" for x in ratios]
                    + [f"{r['fast_s'].get('4', float('nan')):.1f}",
                       f"{r['fast_cpu_s'].get('4', float('nan')):.1f}",
                       f"{sum(r['fast_cpu_s'].values()):.1f}", f"{r['pca8_s']:.2f}",
                       f"{r['load'][0]:.1f}-{r['load'][1]:.1f}", r["commit"]])
    print(table(hdr, rows))
    ex = [r["exact_s"] for r in recs.values() if r["exact_s"]]
    print(f"\n{len(recs)} inputs; worst fast/exact {worst[0]:.4f} ({worst[1]}); exact ladder "
          f"wall {min(ex):.1f}-{max(ex):.1f} s, over 120 s: "
          f"{sum(e > 120 for e in ex)}")


def _profiled():
    """Wrap the fast VQ's stages (partition, cell distances, cell PNNs) with CPU/wall
    timers by replacing the names in luxel.compress._cells; returns the totals dict."""
    from luxel.compress import _cells

    tot = {"partition": [0.0, 0.0], "distances": [0.0, 0.0], "pnn": [0.0, 0.0],
           "cells": [], "levels": 0}

    def wrap(key, fn):
        def w(*a, **k):
            t0, c0 = time.perf_counter(), time.process_time()
            r = fn(*a, **k)
            tot[key][0] += time.perf_counter() - t0
            tot[key][1] += time.process_time() - c0
            if key == "partition":
                tot["levels"] += 1
                tot["cells"].append((len(r), min(map(len, r)), max(map(len, r))))
            return r
        return w
    _cells.partition = wrap("partition", _cells.partition)
    _cells.tri_distances = wrap("distances", _cells.tri_distances)
    _cells._batch_pnn = wrap("pnn", _cells._batch_pnn)
    return tot


def scale_one(name, n, base_n, cell=None, profile=False) -> None:
    import resource

    from luxel.compress import suite

    t = suite.enlarge(suite.cached(name, base_n), n, seed=2)
    tot = _profiled() if profile else None
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    l0 = os.getloadavg()[0]
    t0, c0 = time.perf_counter(), time.process_time()
    f = vq(t, ratio=4, method="fast", codebook="uint8", **({"cell": cell} if cell else {}))
    vq_s, vq_cpu = time.perf_counter() - t0, time.process_time() - c0
    t0 = time.perf_counter()
    p = pca(t, k=8)
    pca_s = time.perf_counter() - t0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"SCALE {name} {n} cell {cell or 'default'} vq_fast_4 {vq_s:.1f} s (cpu {vq_cpu:.1f}"
          f" s) psnr {f.metrics.psnr:.2f} pca8 {pca_s:.2f} s (psnr {p.metrics.psnr:.2f}) "
          f"input {t.nbytes / 2**20:.0f} MiB peak_rss {rss:.0f} MiB (before {rss0:.0f}) "
          f"load {l0:.1f}-{os.getloadavg()[0]:.1f}", flush=True)
    if tot is not None:
        print("  PROFILE " + "; ".join(f"{k} {tot[k][0]:.1f} s wall {tot[k][1]:.1f} s CPU"
                                       for k in ("partition", "distances", "pnn"))
              + f"; levels {tot['levels']}; cells per level (count, min, max) {tot['cells']}",
              flush=True)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", nargs="*", default=None, help="suite inputs (none: default list)")
    ap.add_argument("--scale", default=None, help="sizes, e.g. 100000,200000,500000,1000000")
    ap.add_argument("--input", default="dense-di-low", help="suite input --scale draws from")
    ap.add_argument("--scale-one", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--out", type=Path, default=None,
                    help="--suite: append one JSON line per input to this file")
    ap.add_argument("--table", type=Path, default=None,
                    help="print the per-input table of a --suite --out file")
    ap.add_argument("--exact4", action="store_true",
                    help="--suite: also time the exact 4:1 alone (the ladder bounds it)")
    ap.add_argument("--profile", action="store_true",
                    help="--scale: CPU and wall of the fast VQ's stages, cell sizes")
    ap.add_argument("--cell", type=int, default=None, help="fast VQ cell size (--scale)")
    ap.add_argument("--n", type=int, default=500_000, help="synthetic textures")
    ap.add_argument("--textures", type=Path, help="(N, res, res) .npy of T values")
    ap.add_argument("--store", type=Path, help="a luxel store with baked PLTs (read only)")
    ap.add_argument("--frame", type=int, default=0, help="frame of --store (default 0)")
    ap.add_argument("--subset", type=int, default=20_000, help="textures for exact PNN")
    ap.add_argument("--ratios", default=None,
                    help="default 2,4,16,64 (2,4,8,16,32,64 with --suite)")
    ap.add_argument("--plot", type=Path, default=None,
                    help="PNG of the curve (default docs/compress_rd.png for synthetic "
                         "textures, docs/compress_rd_baked.png otherwise)")
    a = ap.parse_args(argv)
    if a.table is not None:
        suite_table(a.table, [float(r) for r in (a.ratios or "2,4,8,16,32,64").split(",")])
        return
    if a.suite is not None:
        n = a.n if a.n != 500_000 else 20_000
        if a.suite == ["all"]:
            from luxel.compress import suite
            a.suite = suite.names()
        suite_bench(a.suite or SUITE_DEFAULT, n, a.subset,
                    [float(r) for r in (a.ratios or "2,4,8,16,32,64").split(",")], a.exact4,
                    a.out)
        return
    if a.scale_one is not None:
        scale_one(a.input, a.scale_one, 20_000, a.cell, a.profile)
        return
    if a.scale is not None:
        import subprocess
        print(f"# bench_compress --scale: {machine()}; commit {commit()}; "
              f"{time.strftime('%Y-%m-%d %H:%M')}", flush=True)
        for n in [int(v) for v in a.scale.split(",")]:
            subprocess.run([sys.executable, __file__, "--scale-one", str(n), "--input",
                            a.input] + (["--cell", str(a.cell)] if a.cell else [])
                           + (["--profile"] if a.profile else []), check=True)
        return
    if a.textures and a.store:
        ap.error("give --textures or --store, not both")
    if a.store:
        import luxel.store as ls

        st = ls.open(a.store)
        t0 = time.perf_counter()
        baked = st.plts(a.frame)
        t, bp = baked.textures, baked.params
        status = st.plt_status(a.frame)
        model = bp.get("model")
        desc = ", ".join(f"{k}={bp[k]}" for k in ("bounces", "albedo") if k in bp)
        src = (f"{a.store} frame {a.frame % st.n_frames}: {model}"
               f"{' ' + desc if desc else ''}, {bp.get('samples')} samples, "
               f"{status['dtype']} texels, read in {time.perf_counter() - t0:.1f} s")
    elif a.textures:
        t = np.load(a.textures).astype(np.float32)
        src = str(a.textures)
    else:
        t0 = time.perf_counter()
        t = synthetic.textures(a.n, seed=0)
        src = f"synthetic.textures({a.n}, seed=0), {time.perf_counter() - t0:.1f} s"
    if a.plot is None:
        a.plot = Path("docs/compress_rd.png" if not (a.store or a.textures)
                      else "docs/compress_rd_baked.png")
    N, res = len(t), t.shape[-1]
    sub = t[np.random.default_rng(1).permutation(N)[:min(a.subset, N)]]
    ratios = [float(r) for r in (a.ratios or "2,4,16,64").split(",")]
    print(f"# bench_compress: {N} textures {res}x{res} ({src}); {machine()}; "
          f"{get_threads()} threads\n")

    # baselines for time ratios
    cov = np.cov(sub.reshape(len(sub), -1).T)
    eigh_s = best_of(lambda: np.linalg.eigh(cov))  # first call pays LAPACK start-up
    x = sub.reshape(len(sub), -1)
    cb = x[:: 4]
    t0 = time.perf_counter()
    d = (x * x).sum(1)[:, None] - 2 * x @ cb.T + (cb * cb).sum(1)[None]
    lab = d.argmin(1)
    np.add.at(np.zeros_like(cb), lab, x)
    kmeans_s = time.perf_counter() - t0
    print(f"baselines: numpy eigh 256x256 {eigh_s * 1e3:.1f} ms; one k-means iteration "
          f"(BLAS assignment) of {len(x)} textures to {len(cb)} codewords {kmeans_s:.2f} s\n")

    rows, pts = [], {}
    c = cull(t)
    rows.append(row("cull (float32 texels)", c.metrics, f"removed {c.fraction_removed:.1%}"))
    kept_u8 = c.mask.sum() * res * res + (N + 7) // 8
    rows.append(["cull (uint8 texels, computed)", f"{kept_u8 / N:.2f}",
                 f"{N * res * res / kept_u8:.1f}", "inf", "0.000", "-", "-", "lossless"])
    n_distinct: dict[int, int] = {}

    def too_big(x, r, label):
        # AO bakes hold many identical (black) textures: a ratio may ask for more codewords
        # than there are distinct textures, which vq() refuses; say so in the table.
        if id(x) not in n_distinct:
            n_distinct[id(x)] = len(np.unique(x.reshape(len(x), -1), axis=0))
        d = n_distinct[id(x)]
        if round(len(x) / r) <= d:
            return False
        rows.append([f"VQ {r:g}:1 ({label})", "-", "-", "-", "-", "-", "-",
                     f"n/a: only {d} distinct textures (lossless at {len(x) / d:.1f}:1)"])
        return True

    for r in ratios:
        if too_big(sub, r, f"{len(sub)} subset"):
            continue
        e = vq(sub, ratio=r, codebook="uint8")
        f = vq(sub, ratio=r, method="fast", codebook="uint8")
        rows.append(row(f"VQ exact {r:g}:1 ({len(sub)} subset)", e.metrics))
        q = f.metrics.mse / e.metrics.mse
        rows.append(row(f"VQ fast {r:g}:1 ({len(sub)} subset)", f.metrics,
                        f"MSE fast/exact {q:.4f}"))
        pts.setdefault("VQ exact (subset)", []).append(e.metrics)
        print(f"  VQ {r:g}:1 subset: exact {e.metrics.encode_s:.1f} s, fast "
              f"{f.metrics.encode_s:.1f} s, MSE ratio {q:.4f}", flush=True)
    for r in ratios:
        if too_big(t, r, "full set"):
            continue
        f = vq(t, ratio=r, method="fast", codebook="uint8")
        rows.append(row(f"VQ fast {r:g}:1 (K={f.size})", f.metrics))
        pts.setdefault("VQ fast", []).append(f.metrics)
        print(f"  VQ fast {r:g}:1 full: {f.metrics.encode_s:.1f} s", flush=True)
    for k in (4, 8, 16):
        for co in ("float16", "uint8"):
            p = pca(t, k=k, coefficients=co)
            rows.append(row(f"PCA {k} ({co})", p.metrics))
            pts.setdefault(f"PCA {co}", []).append(p.metrics)
    print(table(["representation", "B/particle", "ratio", "PSNR dB", "max err", "encode s",
                 "decode s", "note"], rows))
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    for name, ms in pts.items():
        ax.plot([m.bytes_per_particle for m in ms], [m.psnr for m in ms], "o-", label=name)
    ax.axvline(res * res, color="grey", ls=":", label="raw uint8")
    ax.set_xscale("log")
    ax.set_xlabel("bytes per particle (everything needed to decode)")
    ax.set_ylabel("PSNR dB (peak 1.0)")
    ax.set_title(f"luxel.compress, {N} textures {res}x{res}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    a.plot.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.plot)
    print(f"\nplot: {a.plot}")


if __name__ == "__main__":
    main()
