"""Baking into a store: chunks written as they finish, resumable after any interruption."""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .. import accel as _accel
from ..config import get_threads, threads as _threads
from ..scene import Scene
from . import _check, neighbours_for, recipe_chunk
from .models import BakeError, Model

#: Particles per unit of work (and per zarr chunk of the texture array): ~1M texels, a
#: second or two of work, so an interruption loses little and the bar moves often.
CHUNK_SIZE = 4096


def bake_to_store(
    store,
    model: Model,
    resolution: int = 16,
    samples: int | None = None,
    seed: int = 0,
    frames: Sequence[int] | None = None,
    progress: bool = True,
    *,
    force: bool = False,
    dtype: str = "uint8",
    chunk_size: int = CHUNK_SIZE,
    parametrization: str = "latlong",
    sampler: str = "sobol",
    estimator: str | None = None,
    prepass_samples: int | None = None,
    threads: int | None = None,
) -> dict:
    """Bake frames of a store into it, resuming a bake with the same parameters.

    Parameters
    ----------
    store : luxel.store.Store opened "r+", or a path to one
    model, resolution, samples, seed, parametrization, sampler, estimator, prepass_samples :
        as :func:`luxel.baking.bake`
    frames : frame indices (default: all frames of the store)
    force : discard an existing bake of a frame made with other parameters (else StoreError)
    dtype : "uint8" (default, as the paper: quantised over [0, model.scale()]) or "float16"
    chunk_size : particles per chunk

    Each finished chunk is written (texture chunk first, then its done flag) before the next
    starts, so Ctrl-C or kill -9 loses at most the chunks in flight, and running the same call
    again continues with the rest; the result is bit-for-bit that of an uninterrupted bake.
    The gather's pre-pass is kept the same way (float16) until the final pass is complete.

    Returns
    -------
    dict with ``frames``, ``chunks_baked``, ``chunks_skipped`` (final pass), ``rays`` (both
    passes), ``seconds``.
    """
    from ..store import Store
    from ..store import open as open_store

    st = store if isinstance(store, Store) else open_store(store, mode="r+")
    recipe = _check(model, resolution, samples, seed, parametrization, sampler, estimator,
                    prepass_samples)
    ks = list(range(st.n_frames)) if frames is None else [int(k) for k in frames]
    for k in ks:
        if not 0 <= k < st.n_frames:
            raise BakeError(f"{st.path}: frame {k} is out of range (the store has {st.n_frames})")
    old = {k: _old_params(st, k) for k in ks}
    if not force and samples is None and estimator is None and prepass_samples is None:
        recipe = _adopt_sampling(st, old, recipe, progress)
    params = recipe.params()
    params.pop("luxel_version")  # recorded by the store; a newer luxel may resume
    writers = [st.begin_bake(k, _compatible(old[k], params), n=st.frame_n(k), res=resolution,
                             dtype=dtype, scale=model.scale(), chunk_size=chunk_size,
                             force=force, prepass=recipe.gathers) for k in ks]
    todo = []
    for k, w in zip(ks, writers):
        pend = w.pending()
        pre = w.prepass_pending() if (recipe.gathers and pend) else []
        todo.append((k, w, pre, pend))

    def count(k: int, chunks: list[int]) -> int:
        return sum(min(chunk_size * (c + 1), st.frame_n(k)) - chunk_size * c for c in chunks)

    total = sum(count(k, pre) + count(k, pend) for k, _, pre, pend in todo)
    skipped = sum(int(w.done().sum()) for w in writers)
    bar = None
    if progress and total > 0:
        from tqdm import tqdm

        bar = tqdm(total=total, unit="particle", unit_scale=True, desc="bake", file=sys.stderr,
                   dynamic_ncols=True, smoothing=0.05)
    if progress and skipped:
        print(f"luxel: resuming: {skipped} chunk(s) already baked, {total} particles to go",
              file=sys.stderr)
    t0 = time.perf_counter()
    rays = 0
    baked = 0

    def tick(k: int, what: str, n_done: int, nr: int) -> None:
        nonlocal rays
        rays += nr
        if bar is not None:
            dt = max(time.perf_counter() - t0, 1e-9)
            bar.set_description_str(what, refresh=False)
            bar.set_postfix_str(f"frame {k}, {rays / dt / 1e6:.1f} Mrays/s", refresh=False)
            bar.update(n_done)

    try:
        with _threads(threads if threads is not None else get_threads()):
            for k, writer, pre_pending, pending in todo:
                if not pending:
                    writer.finish()
                    continue
                frame = st.scene[k]
                acc = _accel.build(frame)
                nb = neighbours_for(acc, model)
                prev = None
                if recipe.gathers:
                    pre = recipe.prepass()
                    for c in pre_pending:
                        s, e = writer.chunk_range(c)
                        tex, nr = recipe_chunk(acc, pre, s, e, nb)
                        writer.write_prepass_chunk(c, tex)
                        tick(k, "bake pre-pass", e - s, nr)
                    # Read back what the store holds (float16), so that a resumed bake and
                    # an uninterrupted one read the same bits.
                    prev = writer.read_prepass()
                for c in pending:
                    s, e = writer.chunk_range(c)
                    tex, nr = recipe_chunk(acc, recipe, s, e, nb, prev)
                    writer.write_chunk(c, tex)
                    baked += 1
                    tick(k, "bake", e - s, nr)
                writer.finish()
    finally:
        if bar is not None:
            bar.close()
    return {"frames": ks, "chunks_baked": baked, "chunks_skipped": skipped, "rays": rays,
            "seconds": time.perf_counter() - t0}


#: Parameters a bake takes by default when not given (they may change between versions).
_SAMPLING = ("samples", "estimator", "prepass_samples")


def _old_params(st, k: int) -> dict | None:
    """The parameters of frame ``k``'s existing bake (None: none, or damaged — then
    begin_bake reports it), with the estimator spelled out: stores made before the gather
    existed path-traced DI without saying so."""
    try:
        status = st.plt_status(k)
    except Exception:
        return None
    if status is None or not isinstance(status.get("params"), dict):
        return None
    p = dict(status["params"], res=status["res"])
    if p.get("model") == "di" and "estimator" not in p:
        p["estimator"] = "path"
        p["_estimator_implied"] = True
    return p


def _adopt_sampling(st, old: dict, recipe, progress: bool):
    """The recipe with an existing bake's sample counts and estimator, when the caller left
    them to their defaults and the bake is otherwise the same: rerunning the command that
    started a bake continues it, even if a newer luxel has other defaults. ``old``: frame ->
    :func:`_old_params`."""
    for k, p in old.items():
        if p is None:
            continue
        new = recipe.params()
        same = [f for f in set(p) | set(new)
                if f not in _SAMPLING + ("luxel_version", "res", "_estimator_implied")]
        if any(p.get(f) != new.get(f) for f in same) or int(p["res"]) != recipe.resolution:
            return recipe
        key = (p.get("samples"), p.get("estimator"), p.get("prepass_samples"))
        if key == (recipe.samples, recipe.estimator, recipe.prepass_samples):
            return recipe
        try:
            adopted = _check(recipe.model, recipe.resolution, p.get("samples"), recipe.seed,
                             recipe.parametrization, recipe.sampler, p.get("estimator"),
                             p.get("prepass_samples"))
        except BakeError:
            return recipe
        if progress:
            what = (f"{adopted.prepass_samples} + {adopted.samples}" if adopted.gathers
                    else str(adopted.samples))
            print(f"luxel: {st.where(k)} was started with {what} samples"
                  + (f" ({adopted.estimator})" if adopted.estimator else "")
                  + "; continuing with those (give --samples/--estimator to choose, "
                  "--force to start over)", file=sys.stderr)
        return adopted
    return recipe


def _compatible(old: dict | None, params: dict) -> dict:
    """``params`` as the existing bake ``old`` (:func:`_old_params`) spells them when they
    mean the same: without the estimator, for a store that path-traced DI without saying so."""
    if old is not None and old.get("_estimator_implied") and params.get("estimator") == "path":
        return {f: v for f, v in params.items() if f != "estimator"}
    return params


def prepare_store(input_path: str | os.PathLike[str], output: str | os.PathLike[str] | None,
                  read_options: dict | None = None):
    """The store to bake into: ``output`` (created from ``input_path`` if it does not exist),
    or ``input_path`` itself when it is a store and no other output is given.

    An existing output must hold the same scene as the input (frame count, particle counts
    and the first frame's positions), else BakeError: nothing already baked is touched.
    """
    from ..io import read
    from ..store import create
    from ..store import open as open_store

    src = Path(input_path)
    out = Path(output) if output is not None else None
    if _is_store(src) and (out is None or out.resolve() == src.resolve()):
        return open_store(src, mode="r+")
    if out is None:
        raise BakeError(f"{src}: give -o OUT.zarr (the store to bake into)")
    scene: Scene = read(src, **(read_options or {}))
    if out.exists() and any(out.iterdir()) if out.is_dir() else out.exists():
        st = open_store(out, mode="r+")
        if st.n_frames != len(scene):
            raise BakeError(f"{out} holds {st.n_frames} frame(s) but {src} has {len(scene)}: "
                            "it was made from another input; choose another -o")
        f0 = scene[0]
        if st.frame_n(0) != len(f0) or not np.array_equal(st.scene[0].positions, f0.positions):
            raise BakeError(f"{out} holds another scene than {src} (frame 0 differs); "
                            "choose another -o")
        return st
    return create(out, scene)


def _is_store(p: Path) -> bool:
    return p.is_dir() and (p / "zarr.json").exists()
