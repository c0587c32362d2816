"""Benchmark: every documented way of rendering against the prepared path, same run.

Usage::

    .venv/bin/python bench/bench_front_doors.py --store DIR/cb90x90x64_ao.zarr [--frames 60]

(the store of ``bench_table3.py --prepare DIR``: the 0.5M block with AO textures and pca8).

A new user renders with :func:`luxel.render` on whatever they hold: the opened store, the
textures as an array (float32 or float64), the ``PLTs`` that ``luxel.bake`` returned, a
compressed representation; the CLI's ``--bench``. Each column renders the same orbit (1024x1024
by default, all threads), the columns taking turns ``--block`` frames at a time so that the
drift of a shared machine falls on all alike; fps = frames / the column's total time after one
warm-up frame. The baseline is the prepared path: one :class:`luxel.rendering.Renderer`
holding the frame's textures, rendering into a reused buffer. The documented calls are
timed as users type them (a new image per call, no ``out=``) and, for the store call, also
with ``out=``. The ratio column is fps / the baseline's fps; the target is >= 0.85. On
luxel 0.2 (``PYTHONPATH`` at an older checkout) the same calls are timed against that
version's prepared path (``plts=load_plts(...)``, a prebuilt acceleration structure), under
the same row names.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from _common import commit, machine, table  # noqa: E402

import luxel  # noqa: E402


def columns(st, rep_pca: str | None) -> dict:
    """name -> (callable(camera) rendering one image)."""
    try:
        from luxel.baking import PLTs
        from luxel.rendering import Renderer
    except ImportError:  # luxel 0.2 (before the Renderer): its prepared path is the baseline
        return _columns_02(st, rep_pca)
    from luxel.compress import load_rep

    f = st.scene[0]
    tex32 = st.plts(0).textures
    tex64 = tex32.astype(np.float64)
    plts = PLTs(tex32, {"parametrization": "latlong"}, (0,))
    r = Renderer(st)
    out = None

    def buf(c):
        nonlocal out
        if out is None or out.shape[:2] != (c.height, c.width):
            out = np.empty((c.height, c.width, 3), np.float32)
        return out

    cols = {
        "prepared: Renderer(store).render(cam, 'plt', out=buf)  [baseline]":
            lambda c: r.render(c, "plt", out=buf(c)),
        "luxel.render(store, cam, 'plt')": lambda c: luxel.render(st, c, "plt"),
        "luxel.render(luxel.open(path), cam, 'plt'), opened per call":
            lambda c: luxel.render(luxel.open(st.path), c, "plt"),
        "luxel.render(store, cam, 'plt', out=buf)": lambda c: luxel.render(st, c, "plt",
                                                                          out=buf(c)),
        "luxel.render(frame, cam, 'plt', plts=float32 array)":
            lambda c: luxel.render(f, c, "plt", plts=tex32),
        "luxel.render(frame, cam, 'plt', plts=float64 array)":
            lambda c: luxel.render(f, c, "plt", plts=tex64),
        "luxel.render(frame, cam, 'plt', plts=PLTs)": lambda c: luxel.render(f, c, "plt",
                                                                           plts=plts),
    }
    if rep_pca:
        pca = load_rep(st, 0, rep_pca)
        rp = Renderer(st)
        cols[f"prepared: Renderer(store).render(cam, 'plt', plts='{rep_pca}', out=buf)  [pca baseline]"] = \
            lambda c: rp.render(c, "plt", plts=rep_pca, out=buf(c))
        cols[f"luxel.render(store, cam, 'plt', plts='{rep_pca}')"] = \
            lambda c: luxel.render(st, c, "plt", plts=rep_pca)
        cols["luxel.render(frame, cam, 'plt', plts=PCA object)"] = \
            lambda c: luxel.render(f, c, "plt", plts=pca)
    rs = Renderer(st)
    cols["prepared: Renderer(store).render(cam, 'phong-shadows', out=buf)  [phong baseline]"] = \
        lambda c: rs.render(c, "phong-shadows", out=buf(c))
    cols["luxel.render(store, cam, 'phong-shadows')"] = \
        lambda c: luxel.render(st, c, "phong-shadows")
    return cols


def _columns_02(st, rep_pca: str | None) -> dict:
    """The same calls on luxel 0.2, whose prepared path was ``plts=load_plts(...)`` with a
    prebuilt acceleration structure (what its CLI and benchmarks used)."""
    import importlib

    lr = importlib.import_module("luxel.render")
    from luxel.bake import PLTs
    from luxel.compress import load_rep

    f = st.scene[0]
    tex32 = st.plts(0)[0]
    tex64 = tex32.astype(np.float64)
    plts = PLTs(tex32, {"parametrization": "latlong"}, (0,))
    src, acc = lr.load_plts(st, 0, "raw"), lr.accel_for(f)
    out = {}

    def buf(c):
        return out.setdefault((c.height, c.width), np.empty((c.height, c.width, 3), np.float32))

    cols = {
        "prepared: Renderer(store).render(cam, 'plt', out=buf)  [baseline]":
            lambda c: lr.render(f, c, "plt", plts=src, out=buf(c)),
        "luxel.render(store, cam, 'plt')": lambda c: lr.render(st, c, "plt"),
        "luxel.render(luxel.open(path), cam, 'plt'), opened per call":
            lambda c: lr.render(luxel.open(st.path), c, "plt"),
        "luxel.render(store, cam, 'plt', out=buf)": lambda c: lr.render(st, c, "plt", out=buf(c)),
        "luxel.render(frame, cam, 'plt', plts=float32 array)":
            lambda c: lr.render(f, c, "plt", plts=tex32),
        "luxel.render(frame, cam, 'plt', plts=float64 array)":
            lambda c: lr.render(f, c, "plt", plts=tex64),
        "luxel.render(frame, cam, 'plt', plts=PLTs)": lambda c: lr.render(f, c, "plt", plts=plts),
    }
    if rep_pca:
        psrc, pca = lr.load_plts(st, 0, rep_pca), load_rep(st, 0, rep_pca)
        cols[f"prepared: Renderer(store).render(cam, 'plt', plts='{rep_pca}', out=buf)  [pca baseline]"] = \
            lambda c: lr.render(f, c, "plt", plts=psrc, out=buf(c))
        cols[f"luxel.render(store, cam, 'plt', plts='{rep_pca}')"] = \
            lambda c: lr.render(st, c, "plt", plts=rep_pca)
        cols["luxel.render(frame, cam, 'plt', plts=PCA object)"] = \
            lambda c: lr.render(f, c, "plt", plts=pca)
    cols["prepared: Renderer(store).render(cam, 'phong-shadows', out=buf)  [phong baseline]"] = \
        lambda c: lr.render(f, c, "phong-shadows", accel=acc, out=buf(c))
    cols["luxel.render(store, cam, 'phong-shadows')"] = lambda c: lr.render(st, c, "phong-shadows")
    return cols


def interleaved(cols: dict, cams, block: int) -> dict:
    for fn in cols.values():
        fn(cams[0])  # warm-up: compilation, the structures of the frame
    total = dict.fromkeys(cols, 0.0)
    for b0 in range(0, len(cams), block):
        for name, fn in cols.items():
            t = time.perf_counter()
            for c in cams[b0:b0 + block]:
                fn(c)
            total[name] += time.perf_counter() - t
    return {name: len(cams) / t for name, t in total.items()}


def cli_bench(store: Path, frames: int, size: int, plt: str) -> float:
    exe = str(Path(sys.executable).with_name("luxel"))
    r = subprocess.run([exe, "render", str(store), "--shading", "plt", "--plt", plt, "--orbit",
                        str(frames), "--size", f"{size}x{size}", "--bench", "-q"],
                       capture_output=True, text=True, check=True)
    return float(json.loads(r.stdout.strip().splitlines()[-1])["fps"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", type=Path, required=True)
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--block", type=int, default=10)
    ap.add_argument("--size", type=int, default=1024)
    args = ap.parse_args()
    st = luxel.open(args.store)
    f = st.scene[0]
    cams = luxel.Camera.fit(f, width=args.size, height=args.size).orbit(args.frames)
    pca = "pca8" if "pca8" in st.reps(0) else None
    cols = columns(st, pca)
    fps = interleaved(cols, cams, args.block)
    fps["luxel render STORE --shading plt --orbit N --bench (CLI, own process)"] = \
        cli_bench(args.store, args.frames, args.size, "raw")
    base = next(v for k, v in fps.items() if "[baseline]" in k)
    pbase = next((v for k, v in fps.items() if "[pca baseline]" in k), None)
    hbase = next(v for k, v in fps.items() if "[phong baseline]" in k)
    rows = []
    for name, v in fps.items():
        ref = hbase if "phong" in name else (pbase if ("pca" in name.lower() and pbase) else base)
        rows.append([name, f"{v:.1f}", f"{v / ref:.2f}"])
    print(f"# bench_front_doors — {time.strftime('%Y-%m-%d')} — commit {commit()}")
    print(f"# machine: {machine()}")
    print(f"# {args.store.name}: {len(f)} particles; {args.frames}-frame orbit, "
          f"{args.size}x{args.size}, {luxel.config.get_threads()} threads, columns "
          f"interleaved in blocks of {args.block}")
    print(table(["call", "fps", "/ its baseline"], rows))


if __name__ == "__main__":
    main()
