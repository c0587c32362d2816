"""Benchmark: the bake on a Dask LocalCluster against the local threaded bake, same run.

Usage::

    PYTHONPATH=src python bench/bench_cluster.py [--block 90,90,64] [--frames 2] [--chunk 4096]
                                                 [--runs local,c2x1,c1x1] [--tasks 2000]
                                                 [--samples 36]

Scene: ``--frames`` frames of ``cracked_block(*block)`` (frame f scaled by 1 + 0.01 f, so the
frames differ), AO at ``--samples`` samples (default: the recipe's default), 16x16, uint8, chunks of ``--chunk`` particles.
Runs (each into a fresh store, the same recipe; bits compared with the first run):

* ``local``: ``bake_to_store`` on this process, all cores (numba threads);
* ``c2x1``: ``bake_to_store(client=...)`` on ``LocalCluster(2 workers x 1 thread)``, one numba
  thread per task;
* ``c1x1``: the same on 1 worker x 1 thread.

Cluster start-up (processes, imports, loading the numba kernels on a first tiny bake) is timed
apart and not in the bake time. Also measured: the scheduler's per-task overhead (``--tasks``
no-op tasks, submitted at once, on the 2-worker cluster), a frame's set-up on a worker (read
from the store, BVH, neighbour lists), and the peak RSS of each worker process after its bake.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import commit, machine, table  # noqa: E402

import luxel  # noqa: E402
from luxel import accel  # noqa: E402
from luxel.baking import AmbientOcclusion, Recipe, bake_to_store, neighbours_for  # noqa: E402
from luxel.scene import Frame, Scene, examples  # noqa: E402
from luxel.store import create  # noqa: E402
from luxel.store import open as open_store  # noqa: E402


def _noop(i: int) -> int:
    return i


def _peak_rss_mb() -> float:
    # VmHWM, not ru_maxrss: Linux carries ru_maxrss across fork + exec, so a spawned Dask
    # worker reports at least its parent's peak at the time it was started (measured: a child
    # spawned by a 2 GB process said 2075 MB having used 27 MB). Self-contained, and copied in
    # bench_cluster_compress.py / bench_cluster_series.py, because it runs on the workers
    # (client.run pickles a __main__ function by value; bench/ is not importable there).
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _scene(block, frames) -> Scene:
    f0 = examples.cracked_block(*block)[0]
    return Scene([Frame(f0.positions * np.float32(1 + 0.01 * f), f0.radii)
                  for f in range(frames)])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--block", default="90,90,64")
    ap.add_argument("--frames", type=int, default=2)
    ap.add_argument("--chunk", type=int, default=4096)
    ap.add_argument("--runs", default="local,c2x1,c1x1")
    ap.add_argument("--tasks", type=int, default=2000)
    ap.add_argument("--samples", type=int, default=None, help="AO samples per texel (default: the recipe default)")
    ap.add_argument("--dir", default=None, help="where the stores go (default: a temp dir)")
    a = ap.parse_args()
    os.environ["PYTHONPATH"] = os.pathsep.join(
        [str(Path(luxel.__file__).resolve().parents[1]), os.environ.get("PYTHONPATH", "")])
    import distributed

    block = tuple(int(x) for x in a.block.split(","))
    scene = _scene(block, a.frames)
    n = len(scene[0])
    recipe = Recipe(AmbientOcclusion(), 16, a.samples)
    root = Path(a.dir or tempfile.mkdtemp(prefix="bench-cluster-"))
    root.mkdir(parents=True, exist_ok=True)
    print(f"# {machine()}\n# commit {commit()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
          f"\n# cracked_block{block}: {a.frames} frame(s) x {n} particles, AO {recipe.samples} "
          f"samples, 16x16, chunk {a.chunk}; stores in {root}", flush=True)

    t = time.perf_counter()
    acc = accel.build(scene[0])
    nb = neighbours_for(acc, recipe.model)
    setup = time.perf_counter() - t
    acc_mb = sum(getattr(x, "nbytes", 0) for x in acc) / 2**20
    nb_mb = sum(getattr(x, "nbytes", 0) for x in nb) / 2**20
    print(f"frame set-up here (BVH + neighbour lists, all threads): {setup:.2f} s; "
          f"BVH {acc_mb:.0f} MB, neighbour lists {nb_mb:.0f} MB, scene "
          f"{(scene[0].positions.nbytes + scene[0].radii.nbytes) / 2**20:.0f} MB", flush=True)
    del acc, nb

    warm = root / "warm.zarr"
    create(warm, examples.cracked_block(8, 8, 6))
    rows, first = [], None
    results = {}
    for run in a.runs.split(","):
        out = root / f"{run}.zarr"
        shutil.rmtree(out, ignore_errors=True)
        create(out, scene)
        extra = ""
        if run == "local":
            t = time.perf_counter()
            r = bake_to_store(out, recipe, chunk_size=a.chunk, progress=False)
            wall = time.perf_counter() - t
            mem = f"{_peak_rss_mb():.0f} (this process, whole run)"
        else:
            nw = int(run[1])
            t = time.perf_counter()
            lc = distributed.LocalCluster(n_workers=nw, threads_per_worker=1, processes=True,
                                          host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                          silence_logs=40)
            client = distributed.Client(lc)
            shutil.rmtree(warm / "frames" / "00000" / "plts", ignore_errors=True)
            bake_to_store(warm, recipe, chunk_size=64, progress=False, client=client,
                          threads=1, force=True)
            start = time.perf_counter() - t
            t = time.perf_counter()
            r = bake_to_store(out, recipe, chunk_size=a.chunk, progress=False, client=client,
                              threads=1)
            wall = time.perf_counter() - t
            rss = client.run(_peak_rss_mb)
            mem = " / ".join(f"{v:.0f}" for v in rss.values())
            extra = f"; start-up {start:.1f} s; accel builds {r['accel_builds']}"
            if nw == 2 and a.tasks:
                t = time.perf_counter()
                futs = client.map(_noop, range(a.tasks), pure=False)
                client.gather(futs)
                per = (time.perf_counter() - t) / a.tasks
                results["overhead_ms"] = per * 1e3
                extra += f"; {a.tasks} no-op tasks: {per * 1e3:.2f} ms each"
            client.close()
            lc.close()
        tex = [open_store(out).plts(k).textures for k in range(a.frames)]
        same = "-" if first is None else str(all(np.array_equal(x, y) for x, y in zip(first, tex)))
        first = first if first is not None else tex
        results[run] = wall
        rows.append([run, f"{wall:.1f}", f"{r['rays'] / wall / 1e6:.1f}", same, mem])
        print(f"{run}: {wall:.1f} s{extra}", flush=True)
    print(table(["run", "bake wall s", "Mrays/s", "bits = first run", "peak RSS MB (workers)"],
                rows))
    if "local" in results and "c2x1" in results:
        print(f"c2x1 / local = {results['c2x1'] / results['local']:.3f}")
    if "c1x1" in results and "c2x1" in results:
        print(f"speed-up 1 -> 2 workers = {results['c1x1'] / results['c2x1']:.2f}x")
    shutil.rmtree(root, ignore_errors=True) if a.dir is None else None


if __name__ == "__main__":
    main()
