"""Benchmark: a long series baked on a Dask LocalCluster: frames per hour and memory per worker.

Usage::

    PYTHONPATH=src python bench/bench_cluster_series.py [--block 90,90,64] [--frames 20]
        [--samples 22] [--workers 2] [--chunk 4096]

Scene: ``--frames`` frames of ``cracked_block(*block)`` (0.5M particles for 90,90,64; frame f
scaled by 1 + 0.01 f, so every frame is baked for itself), AO at ``--samples`` samples,
16x16, uint8, on ``LocalCluster(W workers x 1 thread)``, each task on cores / W numba
threads. Cluster start-up and the first (kernel-loading) tiny bake are timed apart. The
store's own timestamps give each frame's finish time; printed: the wall time, frames per
hour (all frames, and the steady rate between the first and the last frame's finish), and
the peak RSS of each worker.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import sys
import tempfile
import time
from datetime import datetime
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import commit, machine  # noqa: E402

import luxel  # noqa: E402
from luxel.baking import AmbientOcclusion, Recipe, bake_to_store  # noqa: E402
from luxel.scene import Frame, Scene, examples  # noqa: E402
from luxel.store import create  # noqa: E402
from luxel.store import open as open_store  # noqa: E402


def _peak_rss_mb() -> float:
    # VmHWM, not ru_maxrss: Linux carries ru_maxrss across fork + exec, so a spawned Dask
    # worker would report at least its parent's peak (see bench_cluster.py). Self-contained
    # because it runs on the workers (client.run), where bench/ is not importable.
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _rss_mb() -> float:
    import psutil

    return psutil.Process().memory_info().rss / 2**20


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--block", default="90,90,64")
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--samples", type=int, default=22)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--chunk", type=int, default=4096)
    ap.add_argument("--dir", default=None)
    a = ap.parse_args()
    os.environ["PYTHONPATH"] = os.pathsep.join(
        [str(Path(luxel.__file__).resolve().parents[1]), os.environ.get("PYTHONPATH", "")])
    import distributed

    block = tuple(int(x) for x in a.block.split(","))
    f0 = examples.cracked_block(*block)[0]
    n = len(f0)
    root = Path(a.dir or tempfile.mkdtemp(prefix="bench-series-"))
    root.mkdir(parents=True, exist_ok=True)
    recipe = Recipe(AmbientOcclusion(), 16, a.samples)
    print(f"# {machine()}\n# commit {commit()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
          f", load {os.getloadavg()[0]:.1f}\n# cracked_block{block}: {a.frames} frames x {n} "
          f"particles, AO {a.samples} samples, 16x16, chunk {a.chunk}, "
          f"LocalCluster({a.workers} x 1)", flush=True)
    out = root / "series.zarr"
    shutil.rmtree(out, ignore_errors=True)
    t = time.perf_counter()
    create(out, Scene([Frame(f0.positions * np.float32(1 + 0.01 * f), f0.radii)
                       for f in range(a.frames)]))
    print(f"store written: {time.perf_counter() - t:.1f} s", flush=True)
    t = time.perf_counter()
    lc = distributed.LocalCluster(n_workers=a.workers, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                  silence_logs=40)
    client = distributed.Client(lc)
    warm = root / "warm.zarr"
    create(warm, examples.cracked_block(8, 8, 6))
    bake_to_store(warm, recipe, chunk_size=64, progress=False, client=client)
    base = client.run(_rss_mb)
    print(f"cluster start-up + kernels: {time.perf_counter() - t:.1f} s; worker RSS "
          f"{' / '.join(f'{v:.0f}' for v in base.values())} MB", flush=True)
    load0 = os.getloadavg()[0]
    t = time.perf_counter()
    start = datetime.now().astimezone()
    r = bake_to_store(out, recipe, chunk_size=a.chunk, progress=False, client=client)
    wall = time.perf_counter() - t
    load1 = os.getloadavg()[0]
    peak = client.run(_peak_rss_mb)
    st = open_store(out)
    fin = sorted(datetime.fromisoformat(st.plt_status(k)["finished"]) for k in range(a.frames))
    steady = (fin[-1] - fin[0]).total_seconds()
    print(f"bake: {wall:.1f} s, {r['rays'] / wall / 1e6:.2f} Mrays/s, accel builds "
          f"{r['accel_builds']}; load {load0:.1f} -> {load1:.1f}")
    rate = f"; {3600 * (a.frames - 1) / steady:.1f} between the first and the last frame's " \
        "finish (store timestamps, 1 s resolution)" if steady > 0 else ""
    print(f"frames per hour: {3600 * a.frames / wall:.1f} (whole run){rate}")
    print(f"first frame finished after {(fin[0] - start).total_seconds():.1f} s")
    print(f"peak RSS per worker: {' / '.join(f'{v:.0f}' for v in peak.values())} MB")
    client.close()
    lc.close()
    if a.dir is None:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
