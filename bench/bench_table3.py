"""Benchmark: the paper's Table 3 on this machine — PLT rendering against Phong + shadows.

Usage::

    .venv/bin/python bench/bench_table3.py --prepare DIR     # bake + compress the stores once
    .venv/bin/python bench/bench_table3.py --stores DIR [--frames 100] [--sizes 0.2,0.5,1]
    .venv/bin/python bench/bench_table3.py --quality DIR     # image error against reference-di

Speed: for ``cracked_block`` at ~0.2M, ~0.5M and ~1M particles, a ``--frames``-frame orbit
around the fitted view at 1024x1024 (the paper's protocol), frames per second = frames /
total wall time after one warm-up frame, output buffer reused, all threads. The columns
take turns, ``--block`` frames each (10), so that the drift of a shared machine (+-20%
over a minute here) falls on all of them alike rather than on whichever ran during a slow
spell. Every column is the documented call ``luxel.render(store, camera, shading,
plts=REP)`` on the opened store (since 0.3; before, the benchmark rendered from textures it
had prepared itself). Columns, all measured in one run: phong-shadows, plt raw, plt vq, plt pca (8 bases), each with the
default (splatting) visibility, and phong-shadows with ray-cast visibility (the renderer of
the foundation issue). The ratio column is plt raw / phong-shadows of the same run.

The stores hold AO textures (default samples, 16x16, uint8): rendering cost does not depend on
what the texels hold. VQ is ``luxel compress --vq 16`` (fast), PCA ``--pca 8`` (uint8
coefficients).

Quality (``--quality``): on ``cracked_block(40, 40, 30)`` (48,000 particles) baked with DI
(3 bounces, default samples), PSNR / SSIM over foreground pixels of plt raw, VQ and PCA
against ``reference-di`` with ``--ref-samples`` samples per pixel (same camera, 512x512),
and of VQ / PCA against raw.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from _common import commit, machine, table  # noqa: E402

import luxel  # noqa: E402
from luxel.scene import examples  # noqa: E402

SIZES = {"0.2": (70, 70, 50), "0.5": (90, 90, 64), "1": (110, 110, 84)}
QUALITY_BLOCK = (40, 40, 30)


def _store_path(root: Path, key: str) -> Path:
    nx, ny, nz = SIZES[key]
    return root / f"cb{nx}x{ny}x{nz}_ao.zarr"


def _sh(cmd: list[str]) -> None:
    import subprocess

    print("$", " ".join(cmd), file=sys.stderr)
    subprocess.run(cmd, check=True)


def prepare(root: Path, sizes: list[str], vq: bool = True) -> None:
    """Bake (AO) and compress one store per size with the luxel command line."""
    from luxel import store as lstore

    luxel_cli = str(Path(sys.executable).with_name("luxel"))
    root.mkdir(parents=True, exist_ok=True)
    for key in sizes:
        p = _store_path(root, key)
        if not p.exists():
            lstore.create(p, examples.cracked_block(*SIZES[key]))
        _sh([luxel_cli, "bake", str(p), "--model", "ao", "-q"])
        st = luxel.open(p)
        have = set(st.reps(0))
        if "pca8" not in have:
            _sh([luxel_cli, "compress", str(p), "--pca", "8", "-q"])
        if vq and "vq16" not in have:
            _sh([luxel_cli, "compress", str(p), "--vq", "16", "--no-cull", "-q"])


def interleaved_fps(source, cams, columns: dict, block: int) -> dict:
    """Frames per second of each column ({name: (shading, render kwargs)}) over the orbit
    ``cams``: the orbit is rendered ``block`` frames at a time, each block by every column in
    turn, so that a slow minute of a shared machine falls on every column alike; fps = frames
    / the column's total time, after one warm-up frame each."""
    out = np.empty((cams[0].height, cams[0].width, 3), np.float32)
    for shading, kw in columns.values():
        luxel.render(source, cams[0], shading, out=out, **kw)  # warm-up (compile, caches)
    total = dict.fromkeys(columns, 0.0)
    for b0 in range(0, len(cams), block):
        for name, (shading, kw) in columns.items():
            t = time.perf_counter()
            for c in cams[b0:b0 + block]:
                luxel.render(source, c, shading, out=out, **kw)
            total[name] += time.perf_counter() - t
    return {name: len(cams) / t for name, t in total.items()}


def speed(root: Path, sizes: list[str], frames: int, size: int, block: int = 10) -> None:
    print(f"# bench_table3 — {time.strftime('%Y-%m-%d')} — commit {commit()}")
    print(f"# machine: {machine()}")
    print(f"# {frames}-frame orbit, {size}x{size}, fitted camera, {luxel.config.get_threads()} "
          f"threads; columns interleaved in blocks of {block} frames; each column is the "
          "documented call luxel.render(store, camera, shading, plts=REP) on the store "
          "opened once with luxel.open")
    rows = []
    for key in sizes:
        st = luxel.open(_store_path(root, key))
        f = st.scene[0]
        cams = luxel.Camera.fit(f, width=size, height=size).orbit(frames)
        columns = {"phong-shadows (ray cast)": ("phong-shadows", {"visibility": "raycast"}),
                   "phong-shadows": ("phong-shadows", {})}
        for rep in ("raw", "vq16", "pca8"):
            if rep == "raw" or rep in st.reps(0):
                columns[f"plt {rep}"] = ("plt", {"plts": rep})
        fps = dict.fromkeys(("plt vq16", "plt pca8"), float("nan"))
        fps.update(interleaved_fps(st, cams, columns, block))
        print(f"  {key}M done: {fps}", file=sys.stderr)
        raw = fps["plt raw"]
        rows.append([f"cracked_block{SIZES[key]}", len(f),
                     f"{fps['phong-shadows (ray cast)']:.1f}", f"{fps['phong-shadows']:.1f}",
                     f"{raw:.1f}", f"{fps['plt vq16']:.1f}", f"{fps['plt pca8']:.1f}",
                     f"{raw / fps['phong-shadows']:.2f}", f"{fps['plt pca8'] / raw:.2f}"])
    print(table(["scene", "N", "phong-shadows, ray cast", "phong-shadows", "plt raw",
                 "plt vq16", "plt pca8", "raw / phong-shadows", "pca / raw"], rows))


def quality(root: Path, ref_samples: int, size: int) -> None:
    from luxel import compress
    from luxel import store as lstore
    from luxel.rendering.comparison import diff

    p = root / "cb40x40x30_di.zarr"
    luxel_cli = str(Path(sys.executable).with_name("luxel"))
    if not p.exists():
        lstore.create(p, examples.cracked_block(*QUALITY_BLOCK))
    _sh([luxel_cli, "bake", str(p), "--model", "di", "--bounces", "3", "-q"])
    st = luxel.open(p)
    for args in (["--pca", "8"], ["--vq", "16"], ["--vq", "64"]):
        name = ("pca" + args[1]) if args[0] == "--pca" else ("vq" + args[1])
        if name not in st.reps(0):
            _sh([luxel_cli, "compress", str(p), *args, "-q"])
    st = luxel.open(p)
    f = st.scene[0]
    cam = luxel.Camera.fit(f, width=size, height=size)
    from luxel.baking.models import model_from_dict

    model = model_from_dict(st.plt_status(0)["params"])
    t = time.perf_counter()
    ref, hits = luxel.render(st, cam, "reference-di", model=model, samples=ref_samples,
                             return_hits=True, progress=True)
    t_ref = time.perf_counter() - t
    luxel.write_npy(root / "q_reference.npy", ref)
    luxel.write_png(root / "q_reference.png", ref)
    imgs = {}
    for rep in ("raw", "vq16", "vq64", "pca8"):
        imgs[rep] = luxel.render(st, cam, "plt", plts=rep)
        luxel.write_png(root / f"q_plt_{rep}.png", imgs[rep])
    print(f"# bench_table3 --quality — {time.strftime('%Y-%m-%d')} — commit {commit()}")
    print(f"# {QUALITY_BLOCK} block, {len(f)} particles, DI {model}, {size}x{size}; "
          f"reference-di {ref_samples} spp took {t_ref:.0f} s")
    rows = []
    mask = hits >= 0
    for rep, img in imgs.items():
        d = diff(img, ref, mask=mask)
        row = [f"plt {rep}", f"{d.rmse:.4f}", f"{d.psnr:.2f}", f"{d.ssim:.4f}"]
        if rep != "raw":
            d2 = diff(img, imgs["raw"], mask=mask)
            row += [f"{d2.psnr:.2f}", f"{d2.ssim:.4f}"]
        else:
            row += ["-", "-"]
        rows.append(row)
    print(table(["image", "RMSE vs reference", "PSNR dB vs reference", "SSIM vs reference",
                 "PSNR dB vs raw", "SSIM vs raw"], rows))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--prepare", type=Path, help="bake and compress the stores into DIR")
    ap.add_argument("--no-vq-1m", action="store_true", help="prepare: skip VQ of the 1M store")
    ap.add_argument("--stores", type=Path, help="measure frame rates with the stores in DIR")
    ap.add_argument("--quality", type=Path, help="image error against reference-di (DIR)")
    ap.add_argument("--ref-samples", type=int, default=1024)
    ap.add_argument("--sizes", default="0.2,0.5,1")
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--block", type=int, default=10,
                    help="frames each column renders in turn (the orbit's length: one column "
                         "after the other, as before session 5)")
    ap.add_argument("--size", type=int, default=1024)
    args = ap.parse_args()
    sizes = [s.strip() for s in args.sizes.split(",")]
    if args.prepare:
        prepare(args.prepare, [s for s in sizes if s != "1"] if args.no_vq_1m else sizes)
        if args.no_vq_1m and "1" in sizes:
            prepare(args.prepare, ["1"], vq=False)
    if args.stores:
        speed(args.stores, sizes, args.frames, args.size, args.block)
    if args.quality:
        quality(args.quality, args.ref_samples, min(args.size, 512))
    if not (args.prepare or args.stores or args.quality):
        ap.error("give --prepare, --stores and/or --quality")


if __name__ == "__main__":
    main()
