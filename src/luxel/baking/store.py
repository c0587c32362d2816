"""Baking into a store: chunks written as they finish, resumable after any interruption.

:func:`bake_to_store` runs the one chunk loop of :mod:`luxel.baking.chunks` with the store's
:class:`~luxel.store.BakeWriter` as the sink; :func:`adopt_sampling` is how a rerun with the
default sampling continues a bake started with other sample counts.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from .. import accel as _accel
from ..config import get_threads, threads as _threads
from ..errors import BakeError
from .chunks import Chunk, Progress, neighbours_for, run_chunks
from .models import Model
from .recipe import Recipe, recipe_of

__all__ = ["CHUNK_SIZE", "adopt_sampling", "bake_to_store"]

#: Particles per unit of work (and per zarr chunk of the texture array): ~1M texels, a
#: second or two of work, so an interruption loses little and the bar moves often.
CHUNK_SIZE = 4096

#: Parameters a bake takes by default when not given (they may change between versions).
_SAMPLING = ("samples", "estimator", "prepass_samples", "counts", "denoise", "ao_estimator")


class _WriterSink:
    """The store's :class:`~luxel.baking.chunks.Sink`: a frame's BakeWriter."""

    def __init__(self, writer, pre_pending: Sequence[int]) -> None:
        self.writer = writer
        self._pre = [(c, *writer.chunk_range(c)) for c in pre_pending]

    def prepass_pending(self) -> Sequence[Chunk]:
        return self._pre

    def write_prepass(self, k: int, start: int, stop: int, textures: np.ndarray) -> None:
        self.writer.write_prepass_chunk(k, textures)

    def read_prepass(self) -> np.ndarray:
        return self.writer.read_prepass()

    def write(self, k: int, start: int, stop: int, textures: np.ndarray, rays: int) -> None:
        self.writer.write_chunk(k, textures)


def bake_to_store(
    store,
    model: Model | Recipe,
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
    client: Any = None,
) -> dict[str, Any]:
    """Bake frames of a store into it, resuming a bake with the same parameters.

    Parameters
    ----------
    store : luxel.store.Store opened "r+", or a path to one
    model : a :class:`Recipe`, or the model with the recipe's other fields (resolution,
        samples, seed, parametrization, sampler, estimator, prepass_samples) as keyword
        arguments, as :func:`luxel.baking.bake`. With the keyword form and samples,
        estimator and prepass_samples all left None (and not ``force``), an existing bake
        that differs only in those continues with its own (:func:`adopt_sampling`).
    frames : frame indices (default: all frames of the store)
    force : discard an existing bake of a frame made with other parameters (else StoreError)
    dtype : "uint8" (default, as the paper: quantised over [0, model.scale()]) or "float16"
    chunk_size : particles per chunk
    client : run the chunks on a Dask cluster: a ``dask.distributed.Client``, ``"local:N"``
        or ``"tcp://HOST:PORT"`` (:mod:`luxel.baking.cluster`; the same bits). Checked
        (scheduler reachable, workers see the store) before anything is written.

    Each finished chunk is written (texture chunk first, then its done flag) before the next
    starts, so Ctrl-C or kill -9 loses at most the chunks in flight, and running the same call
    again continues with the rest; the result is bit-for-bit that of an uninterrupted bake.
    The gather's pre-pass is kept the same way (float16) until the final pass is complete.

    Returns
    -------
    dict with ``frames``, ``chunks_baked``, ``chunks_skipped`` (final pass), ``rays`` (both
    passes), ``seconds``, ``recipe`` (the Recipe baked); on a cluster also
    ``accel_builds`` (frames set up on workers) and ``dashboard``.
    """
    from ..store import Store
    from ..store import open as open_store

    recipe = recipe_of(model, resolution=resolution, samples=samples, seed=seed,
                       parametrization=parametrization, sampler=sampler, estimator=estimator,
                       prepass_samples=prepass_samples)
    st = store if isinstance(store, Store) else open_store(store, mode="r+")
    ks = list(range(st.n_frames)) if frames is None else [int(k) for k in frames]
    for k in ks:
        if not 0 <= k < st.n_frames:
            raise BakeError(f"{st.path}: frame {k} is out of range (the store has {st.n_frames})")
    defaults = not isinstance(model, Recipe) and (samples, estimator, prepass_samples) == (
        None, None, None)
    if defaults and not force:
        recipe, note = adopt_sampling(st, recipe, ks)
        if note and progress:
            print(f"luxel: {note}", file=sys.stderr)
    from .lock import bake_lock, check as check_lock

    check_lock(st.path)
    cl = None
    if client is not None:
        from .cluster import connect_for

        cl = connect_for(client, threads, st, "baking", bool(progress))
    try:
        with bake_lock(st.path):
            out = _bake(st, recipe, ks, progress, force, dtype, chunk_size, threads, cl)
    finally:
        if cl is not None:
            cl.close()
    return out


def _bake(st, recipe: Recipe, ks: list[int], progress: bool, force: bool, dtype: str,
          chunk_size: int, threads: int | None, cl) -> dict[str, Any]:
    old = {k: _old_params(st, k) for k in ks}
    params = recipe.params(version=False)  # the store records the version; a newer may resume
    writers = [st.begin_bake(k, _compatible(old[k], params), n=st.frame_n(k),
                             res=recipe.resolution, dtype=dtype, scale=recipe.model.scale(),
                             chunk_size=chunk_size, force=force, prepass=recipe.gathers)
               for k in ks]
    todo = []
    total = 0  # particles of both passes still to bake
    for k, w in zip(ks, writers):
        pend = [(c, *w.chunk_range(c)) for c in w.pending()]
        pre = w.prepass_pending() if (recipe.gathers and pend) else []
        todo.append((k, w, pre, pend))
        total += sum(e - s for _, s, e in pend)
        total += sum(e - s for s, e in map(w.chunk_range, pre))
    skipped = sum(int(w.done().sum()) for w in writers)
    bar = Progress(total, progress)
    if progress and skipped:
        print(f"luxel: resuming: {skipped} chunk(s) already baked, {total} particles to go",
              file=sys.stderr)
    baked = 0
    extra: dict[str, Any] = {}
    try:
        if cl is not None:
            r = cl.bake(st, recipe, todo, bar)
            baked = r["chunks"]
            extra = {"accel_builds": r["accel_builds"], "dashboard": cl.dashboard}
        else:
            with _threads(threads if threads is not None else get_threads()):
                for k, writer, pre_pending, pending in todo:
                    if pending:
                        acc = _accel.build(st.scene[k])
                        baked += run_chunks(acc, neighbours_for(acc, recipe.model), recipe,
                                            pending, _WriterSink(writer, pre_pending), bar, k)
                    writer.finish()
    finally:
        bar.close()
    return {"frames": ks, "chunks_baked": baked, "chunks_skipped": skipped, "rays": bar.rays,
            "seconds": bar.seconds, "recipe": recipe, **extra}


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


def adopt_sampling(st, recipe: Recipe, frames: Sequence[int]) -> tuple[Recipe, str | None]:
    """``recipe`` with the sample counts and estimator of an existing bake of one of
    ``frames`` of store ``st`` when it is otherwise the same bake, and a note saying so
    (None when nothing was adopted): rerunning the call that started a bake with the
    default sampling continues it, even if a newer luxel has other defaults."""
    for k in frames:
        p = _old_params(st, k)
        if p is None:
            continue
        new = recipe.params(version=False)
        same = [f for f in set(p) | set(new)
                if f not in _SAMPLING + ("luxel_version", "res", "_estimator_implied")]
        if any(p.get(f) != new.get(f) for f in same) or int(p["res"]) != recipe.resolution:
            return recipe, None
        # A bake recorded without counts and denoise sampled every particle alike, unshrunk.
        # One recorded without ao_estimator (AO before session 9) took each texel's own rays.
        key = (p.get("samples"), p.get("estimator"), p.get("prepass_samples"),
               p.get("counts", "uniform"), p.get("denoise", 0.0),
               p.get("ao_estimator", "rays" if p.get("model") == "ao" else None))
        if key == (recipe.samples, recipe.estimator, recipe.prepass_samples, recipe.counts,
                   recipe.denoise, recipe.ao_estimator):
            return recipe, None
        try:
            adopted = recipe.with_sampling(*key)
        except BakeError:
            return recipe, None
        what = (f"{adopted.prepass_samples} + {adopted.samples}" if adopted.gathers
                else str(adopted.samples))
        if adopted.counts != "uniform":
            what += f" (by {adopted.counts})"
        if adopted.denoise:
            what += f", shrinkage {adopted.denoise:g},"
        est = f" ({adopted.estimator})" if adopted.estimator else ""
        if adopted.ao_estimator == "rays" and recipe.ao_estimator == "split":
            est = " (ao_estimator='rays')"
        return adopted, (f"{st.where(k)} was started with {what} samples{est}; continuing "
                         "with those (give samples= or estimator= to choose, force=True to "
                         "start over)")
    return recipe, None


def _compatible(old: dict | None, params: dict) -> dict:
    """``params`` as the existing bake ``old`` (:func:`_old_params`) spells them when they
    mean the same: without the estimator, for a store that path-traced DI without saying so."""
    if old is not None and old.get("_estimator_implied") and params.get("estimator") == "path":
        return {f: v for f, v in params.items() if f != "estimator"}
    return params
