"""Benchmark: memory and time of ``compress_store`` against the number of frames, locally and
on a Dask LocalCluster, per frame and with one shared basis / codebook.

Usage::

    PYTHONPATH=src python bench/bench_cluster_compress.py [--n 50000] [--frames 2,8,24]
        [--modes local,local-shared,c2x1-shared] [--pca 8] [--vq 4] [--sample 20000]

Stores: ``F`` frames of ``n`` particles, 16x16 uint8 PLTs written directly (no bake): frame
k is the seeded synthetic textures of ``luxel.compress.synthetic`` (seed 0) brightened by
2 sin(k) % and requantised, so frames resemble each other like a trajectory's. Each
(mode, F) runs in a fresh child process, so its peak RSS is its own:

* ``local``: ``compress_store(pca=, cull=True)``, a PCA basis per frame;
* ``local-shared``: ``compress_store(pca=, vq=, shared=True, sample=)``, here;
* ``c2x1-shared``: the same with ``client=LocalCluster(2 workers x 1 thread)``: the client's
  peak RSS and each worker's.

Printed: wall seconds (cluster start-up excluded), seconds per frame, peak RSS (MB).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import commit, machine, table  # noqa: E402


def _peak_rss_mb() -> float:
    # VmHWM, not ru_maxrss: Linux carries ru_maxrss across fork + exec, so a spawned Dask
    # worker would report at least its parent's peak (see bench_cluster.py). Self-contained
    # because it runs on the workers (client.run), where bench/ is not importable.
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def make_store(path: Path, n: int, frames: int) -> None:
    """``frames`` frames of ``n`` particles with synthetic uint8 PLTs (one frame in memory)."""
    from luxel.compress.synthetic import textures
    from luxel.scene import Frame, Scene
    from luxel.store import create

    rng = np.random.default_rng(0)
    pos = (rng.random((n, 3)) * 100).astype(np.float32)
    create(path, Scene([Frame(pos, np.ones(n, np.float32))] * frames))
    from luxel.store import open as open_store

    st = open_store(path, mode="r+")
    base = textures(n, 16, seed=0)
    for k in range(frames):
        t = np.clip(np.rint(base * (1 + 0.02 * np.sin(k)) * 255) / 255, 0, 1).astype(np.float32)
        w = st.begin_bake(k, {"model": "synthetic", "frame_brightness": k}, n=n, res=16,
                          chunk_size=65536)
        for c in w.pending():
            s, e = w.chunk_range(c)
            w.write_chunk(c, t[s:e])
        w.finish()


def child(a) -> None:
    import luxel
    from luxel.compress import compress_store

    client = lc = None
    start = 0.0
    if a.mode.startswith("c2x1"):
        import distributed

        os.environ["PYTHONPATH"] = os.pathsep.join(
            [str(Path(luxel.__file__).resolve().parents[1]), os.environ.get("PYTHONPATH", "")])
        t = time.perf_counter()
        lc = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                      host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                      silence_logs=40)
        client = distributed.Client(lc)
        client.run(lambda: __import__("luxel.compress.shared"))
        start = time.perf_counter() - t
    shared = a.mode.endswith("shared")
    kw = dict(pca=a.pca, cull=True, progress=False)
    if shared:
        kw.update(vq=a.vq, shared=True, sample=a.sample)
    t = time.perf_counter()
    r = compress_store(a.store, client=client, **kw)
    wall = time.perf_counter() - t
    workers = list(client.run(_peak_rss_mb).values()) if client is not None else []
    psnr = {}
    for rep in r["reps"]:
        psnr.setdefault(rep["name"], []).append(float(rep["metrics"]["psnr"]))
    print(json.dumps({"wall": wall, "start": start, "client_mb": _peak_rss_mb(),
                      "workers_mb": workers, "reps": len(r["reps"]),
                      "psnr": {k: [min(v), max(v)] for k, v in psnr.items()},
                      "fit_s": r.get("shared", {}).get("fit_s")}))
    if client is not None:
        client.close()
        lc.close()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=50000)
    ap.add_argument("--frames", default="2,8,24")
    ap.add_argument("--modes", default="local,local-shared,c2x1-shared")
    ap.add_argument("--pca", type=int, default=8)
    ap.add_argument("--vq", type=float, default=4.0)
    ap.add_argument("--sample", type=int, default=20000)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--mode", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--store", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        return child(a)
    root = Path(tempfile.mkdtemp(prefix="bench-ccompress-"))
    print(f"# {machine()}\n# commit {commit()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
          f", load {os.getloadavg()[0]:.1f}\n# {a.n} particles per frame, 16x16; pca {a.pca}, "
          f"shared: vq {a.vq:g} + sample {a.sample}", flush=True)
    rows = []
    try:
        for F in (int(x) for x in a.frames.split(",")):
            store = root / f"f{F}.zarr"
            t = time.perf_counter()
            make_store(store, a.n, F)
            print(f"store of {F} frames: {time.perf_counter() - t:.1f} s", flush=True)
            for mode in a.modes.split(","):
                load = os.getloadavg()[0]
                out = subprocess.run([sys.executable, __file__, "--child", "--mode", mode,
                                      "--store", str(store), "--pca", str(a.pca), "--vq",
                                      str(a.vq), "--sample", str(a.sample)],
                                     capture_output=True, text=True)
                if out.returncode:
                    print(out.stderr[-3000:])
                    raise SystemExit(f"{mode} F={F} failed")
                r = json.loads(out.stdout.strip().splitlines()[-1])
                w = " / ".join(f"{x:.0f}" for x in r["workers_mb"]) or "-"
                ps = "; ".join(f"{k} {v[0]:.1f}-{v[1]:.1f}" for k, v in r["psnr"].items()
                               if k != "cull")
                rows.append([str(F), mode, f"{r['wall']:.1f}", f"{r['wall'] / F:.2f}",
                             "-" if r["fit_s"] is None else f"{r['fit_s']:.1f}",
                             f"{r['client_mb']:.0f}", w, ps, f"{load:.1f}"])
                print(" | ".join(rows[-1]), flush=True)
            shutil.rmtree(store, ignore_errors=True)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    print(table(["frames", "mode", "wall s", "s / frame", "fit s", "peak RSS MB (client)",
                 "peak RSS MB (workers)", "PSNR dB", "load at start"], rows))


if __name__ == "__main__":
    main()
