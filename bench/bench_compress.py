"""Rate-distortion benchmark of luxel.compress: cull, VQ (exact PNN on a subset, fast on
the full set), PCA; prints a Markdown table and writes docs/compress_rd.png.

    python bench/bench_compress.py [--n 500000] [--textures PATH.npy] [--subset 20000]
    python bench/bench_compress.py --store OUT.zarr [--frame 0]

Textures are luxel.compress.synthetic unless --textures gives an (N, res, res) float
array of T values, or --store a luxel store with baked PLTs (Store.plts(frame): the T
values as stored, after their uint8/float16 encoding). VQ codebooks are stored as uint8
(as raw textures are). Nothing is written into the store.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import best_of, machine, table  # noqa: E402

from luxel.compress import cull, pca, synthetic, vq  # noqa: E402
from luxel.config import get_threads  # noqa: E402


def row(name, m, extra=""):
    return [name, f"{m.bytes_per_particle:.2f}", f"{m.ratio:.1f}", f"{m.psnr:.2f}",
            f"{m.max_abs_error:.3f}", f"{m.encode_s:.2f}", f"{m.decode_s:.3f}", extra]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=500_000, help="synthetic textures")
    ap.add_argument("--textures", type=Path, help="(N, res, res) .npy of T values")
    ap.add_argument("--store", type=Path, help="a luxel store with baked PLTs (read only)")
    ap.add_argument("--frame", type=int, default=0, help="frame of --store (default 0)")
    ap.add_argument("--subset", type=int, default=20_000, help="textures for exact PNN")
    ap.add_argument("--ratios", default="2,4,16,64")
    ap.add_argument("--plot", type=Path, default=None,
                    help="PNG of the curve (default docs/compress_rd.png for synthetic "
                         "textures, docs/compress_rd_baked.png otherwise)")
    a = ap.parse_args(argv)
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
    ratios = [float(r) for r in a.ratios.split(",")]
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
