"""The first minute of the viewer's background bake: its second kernel compiled beside the
first, and a preview.

On a fresh machine a diffuse-interreflection bake spends its first minute compiling (on 2
idle cores: the path tracer ``di_chunk`` ~36 s, the gather ``gather_chunk`` ~22 s, one core
each), and the gather estimator then bakes its pre-pass over *every* particle before its
first final chunk (the final pass looks the pre-pass up at its hit points). Started after
the viewer's first frame, as before, the first chunk of the demo's 17k-particle DI bake
reached the page after 93 s on an idle machine. So:

* **Compiled beside.** A gathering bake needs two kernels, each compiled on one core: when
  the gather's is not in the on-disk cache (no marker ``bake-gather-<grid|bvh>`` beside the
  warm-up's, :mod:`luxel.view.warmup`), the viewer starts a second process that compiles it
  (``python -m luxel.view.preview --kernel gather -- bake STORE --frames F ...``: the recipe
  as ``luxel bake`` makes it from those options, run on one particle of the real frame with
  empty neighbour lists: the same types as the bake's, so its specialisation is the one the
  bake loads) while the bake's first child compiles the path tracer. Both start after the
  viewer's first frame, as the bake always did (started beside the warm-up at a lower
  priority, they cost the 0.5M cold first frame 5-18 % under load and gained < 2 s); the
  warm-up's later steps (the fused kernels) run at a higher niceness
  (``warmup.LATE_NICE``), so that after the first frame the bake's kernels come first.
* **Preview.** For a gathering DI bake whose frame has no final chunk yet, a path-traced
  bake of the same model at :data:`PREVIEW_SAMPLES` sample(s) per texel runs first (the
  same ``di_chunk`` kernel as the pre-pass: nothing more to compile; ~1.5 s per 4096
  particles on 2 cores at 2 samples, 3 bounces), into a store of that one frame in a
  temporary folder, **held apart from the real bake** (never written into the user's
  store). It is an unbiased estimate of the same quantity (the full B-bounce
  interreflection), only noisier; the page shows it where the real bake has no chunk yet,
  and each chunk of the real bake replaces it as it is written. The real bake's textures
  (and so its bits, its resume, the final picture) are exactly those without a preview.

:func:`preview_textures` is what :mod:`luxel.view.live` merges into the partial textures.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

#: Samples per texel of the preview (path-traced, every bounce). One path per texel leaves
#: many texels at exactly 0 (a path that never reaches the sky): a speckled picture; two
#: look much closer to the finished bake for ~1.8x the cost (looked at on the demo's block).
PREVIEW_SAMPLES = 2
#: ``luxel bake`` options the preview keeps (each takes a value): the model, the texture
#: layout and its storage, so that the preview's codes mean what the real bake's mean.
_KEEP = {"--bounces", "--albedo", "--sky", "--sun", "--res", "--dtype", "--parametrization",
         "--sampler", "--seed", "--threads"}
#: Options the preview replaces: the sampling (and the chunking: the real bake's is used).
_DROP = {"--samples", "--estimator", "--prepass-samples", "--counts", "--denoise",
         "--chunk-size", "--max-distance"}
_FLAGS = {"--force", "--quiet", "-q", "--verbose", "-v"}


def kernels_of(model: str, options: Sequence[str]) -> list[str]:
    """The bake kernels a ``luxel bake --model MODEL OPTIONS`` run uses: "ao" (ao_chunk),
    "di" (di_chunk: the path tracer, the gather's pre-pass and the preview) and "gather"."""
    if model == "ao":
        return ["ao"]
    return ["di"] if _estimator(options) == "path" else ["di", "gather"]


def _estimator(options: Sequence[str]) -> str:
    opts = list(options)
    return opts[opts.index("--estimator") + 1] if "--estimator" in opts[:-1] else "gather"


def gathers(model: str, options: Sequence[str]) -> bool:
    """Whether that bake is a pre-pass plus a gather (the case a preview shortens)."""
    return model == "di" and _estimator(options) != "path"


def _marker(kernel: str, kind: str) -> str:
    return f"bake-{kernel}-{kind}"


def cold(model: str, options: Sequence[str]) -> list[str]:
    """The bake kernels of that run not compiled on this machine yet (for neither kind of
    acceleration structure: the kind is known once the frame's is built)."""
    from .warmup import _marker_dir, marked

    if _marker_dir() is None:
        return []
    return [k for k in kernels_of(model, options)
            if not (marked(_marker(k, "grid")) or marked(_marker(k, "bvh")))]


def spawn_ahead(store_path: str | Path, frame: int, model: str, options: Sequence[str],
                kernels: Sequence[str], nice: int = 0) -> list[subprocess.Popen]:
    """One process per kernel of ``kernels``, compiling it for frame ``frame`` of the store
    (see the module docstring); they die with this process (Linux)."""
    from .live import MODELS

    def lower() -> None:
        os.nice(nice)
        with contextlib.suppress(Exception):
            import ctypes

            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)

    bake = ["bake", str(store_path), "--frames", str(frame), *MODELS[model], *options]
    return [subprocess.Popen([sys.executable, "-m", "luxel.view.preview", "--kernel", k, "--",
                              *bake], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             preexec_fn=lower) for k in kernels]


def ahead_main(argv: Sequence[str]) -> int:
    """``python -m luxel.view.preview --kernel K -- bake STORE --frames F [options]``:
    compile bake kernel K ("ao", "di" or "gather") for frame F of STORE with the recipe
    ``luxel bake`` makes from the options, and mark it compiled."""
    argv = list(argv)
    sep = argv.index("--") if "--" in argv else len(argv)
    ap = argparse.ArgumentParser(prog="python -m luxel.view.preview")
    ap.add_argument("--kernel", required=True, choices=("ao", "di", "gather"))
    a = ap.parse_args(argv[:sep])
    from .. import accel as _accel
    from ..accel._neighbours import empty_neighbours
    from ..baking import Recipe
    from ..baking.chunks import chunk_textures
    from ..cli import parser
    from ..cli._util import model_from_args
    from ..store import open as open_store
    from .warmup import _mark, marked

    args = parser().parse_args(argv[sep + 1:])
    model = model_from_args(args.model, args)
    # As `luxel bake` makes it (cli/bake.py): only the types matter here, not the counts.
    recipe = Recipe(model, args.res, args.samples, args.estimator, args.prepass_samples,
                    args.seed, args.parametrization, args.sampler, args.counts, args.denoise,
                    ao_estimator=getattr(args, "ao_estimator", None))
    st = open_store(args.input)
    frame = st.scene[int(args.frames)]
    acc = _accel.build(frame)
    key = _marker(a.kernel, "bvh" if type(acc).__name__ == "BVHAccel" else "grid")
    if marked(key):
        return 0
    # Empty lists: the same array types as the bake's (so the same specialisation), and
    # one particle: the compile is the work.
    nb = empty_neighbours(len(frame))
    if a.kernel == "gather":
        res = recipe.resolution
        prev = np.zeros((len(frame), res, res), np.float32)  # untouched pages: no memory
        chunk_textures(acc, recipe, 0, 1, nb, prev)
    elif a.kernel == "di":
        chunk_textures(acc, recipe.prepass() if recipe.gathers else recipe, 0, 1, nb)
    else:
        chunk_textures(acc, recipe, 0, 1, nb)
    _mark(key)
    return 0


def preview_options(options: Sequence[str], samples: int) -> list[str] | None:
    """The ``luxel bake`` options of the preview of a DI bake with ``options``: the same
    model and texture storage, path-traced at ``samples`` per texel. None when an option is
    not known here (no preview then, rather than a preview of something else)."""
    out: list[str] = []
    opts = list(options)
    i = 0
    while i < len(opts):
        o = opts[i]
        if o in _FLAGS:
            i += 1
        elif o in _KEEP and i + 1 < len(opts):
            out += [o, opts[i + 1]]
            i += 2
        elif o in _DROP and i + 1 < len(opts):
            i += 2
        else:
            return None
    return out + ["--estimator", "path", "--samples", str(int(samples))]


class Previews:
    """The preview stores of one viewer's bake: frame -> a one-frame store in a temporary
    folder (removed by :meth:`close`). Registered by the real store's path, so that
    :func:`preview_textures` finds them."""

    def __init__(self, store) -> None:
        self.store = store
        self._dir: Path | None = None
        self._paths: dict[int, Path] = {}
        self.failed: set[int] = set()

    def path(self, k: int) -> Path:
        """Frame ``k``'s preview store (made on first use: frame ``k``'s particles only)."""
        p = self._paths.get(k)
        if p is None:
            from ..store import create

            if self._dir is None:
                _sweep()
                self._dir = Path(tempfile.mkdtemp(prefix=_PREFIX))
                (self._dir / "owner").write_text(str(os.getpid()))
            p = self._dir / f"frame-{k}.zarr"
            create(p, self.store.scene, frames=[k])
            self._paths[k] = p
            with _LOCK:
                _ACTIVE[(str(self.store.path), k)] = p
        return p

    def status(self, k: int) -> dict | None:
        """The preview bake's ``plt_status`` of frame ``k`` (None: none begun)."""
        p = self._paths.get(k)
        return None if p is None else _status(p)

    def drop(self, k: int) -> None:
        """Forget frame ``k``'s preview (its real bake is complete)."""
        with _LOCK:
            _ACTIVE.pop((str(self.store.path), k), None)
        p = self._paths.pop(k, None)
        if p is not None:
            shutil.rmtree(p, ignore_errors=True)

    def close(self) -> None:
        """Remove every preview store."""
        for k in list(self._paths):
            self.drop(k)
        if self._dir is not None:
            shutil.rmtree(self._dir, ignore_errors=True)


_ACTIVE: dict[tuple[str, int], Path] = {}
_LOCK = threading.Lock()
_PREFIX = "luxel-preview-"


def _sweep() -> None:
    """Remove the preview folders of viewers that died without cleaning up (SIGTERM, kill
    -9: no ``close``): those whose owner process is gone."""
    for d in Path(tempfile.gettempdir()).glob(_PREFIX + "*"):
        try:
            pid = int((d / "owner").read_text())
            os.kill(pid, 0)  # raises when no such process
        except ProcessLookupError:
            shutil.rmtree(d, ignore_errors=True)
        except (OSError, ValueError):  # not ours to judge (another user's, being made)
            continue


def _status(p: Path) -> dict | None:
    from ..store import open as open_store

    try:
        return open_store(p).plt_status(0)
    except Exception:  # noqa: BLE001 - being made, or removed: no preview
        return None


def preview_status(store, k: int) -> dict | None:
    """The ``plt_status`` of the preview of frame ``k`` of ``store`` (None: none)."""
    with _LOCK:
        p = _ACTIVE.get((str(store.path), k))
    return None if p is None else _status(p)


def _compatible(st: dict | None, pst: dict) -> bool:
    """Whether preview codes mean what the real bake's codes mean (same storage)."""
    if st is None:
        return True
    keys = ("n", "res", "dtype", "scale", "chunk_size", "n_chunks")
    return all(st.get(f) == pst.get(f) for f in keys) and st["params"].get(
        "parametrization", "latlong") == pst["params"].get("parametrization", "latlong")


def preview_textures(store, k: int, st: dict | None) -> tuple[np.ndarray, np.ndarray, dict] | None:
    """Frame ``k``'s preview (codes (N, res, res) as stored, done (N,) bool, its status),
    or None: no preview begun, or one not stored like the real bake ``st``."""
    from ..store import open as open_store

    with _LOCK:
        p = _ACTIVE.get((str(store.path), k))
    if p is None:
        return None
    try:
        ps = open_store(p)
        pst = ps.plt_status(0)
        if pst is None or not _compatible(st, pst):
            return None
        b = ps.plts(0, allow_incomplete=True, decode=False)
        return np.asarray(b.textures), np.asarray(b.done, bool), pst
    except Exception:  # noqa: BLE001 - a preview is a nicety: the real bake alone then
        return None


def stamp(store, k: int) -> Any:
    """What changes when frame ``k``'s preview gets a chunk (for caches and ETags)."""
    pst = preview_status(store, k)
    return None if pst is None else (pst.get("created"), int(pst["chunks_done"]))


if __name__ == "__main__":
    sys.exit(ahead_main(sys.argv[1:]))
