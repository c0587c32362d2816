"""The bake in memory: :func:`bake` (scenes, frames -> :class:`~luxel.PLTs`) and
:func:`bake_frame` (one frame -> an array), both through the one chunk loop of
:mod:`luxel.baking.chunks`."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .. import accel as _accel
from .._plts import PLTs
from ..config import get_threads, threads as _threads
from ..scene import Frame, Scene
from .chunks import Chunk, Progress, as_prepass, enumerate_chunks, neighbours_for, run_chunks
from .models import Model
from .recipe import Recipe, recipe_of

__all__ = ["bake", "bake_frame"]

#: ``on_chunk(k, start, stop, textures, rays)``: called as each final-pass chunk completes.
OnChunk = Callable[[int, int, int, np.ndarray, int], None]


class _ArraySink:
    """The in-memory :class:`~luxel.baking.chunks.Sink`: the frame's textures and pre-pass."""

    def __init__(self, n: int, res: int, pre_chunks: Sequence[Chunk],
                 on_chunk: OnChunk | None) -> None:
        self.out = np.zeros((n, res, res), np.float32)
        self._pre_chunks = pre_chunks
        self._prev: np.ndarray | None = None
        self._on_chunk = on_chunk
        self._shape = (n, res, res)

    def prepass_pending(self) -> Sequence[Chunk]:
        return self._pre_chunks

    def write_prepass(self, k: int, start: int, stop: int, textures: np.ndarray) -> None:
        if self._prev is None:
            self._prev = np.zeros(self._shape, np.float32)
        self._prev[start:stop] = as_prepass(textures)

    def read_prepass(self) -> np.ndarray:
        return self._prev if self._prev is not None else np.zeros(self._shape, np.float32)

    def write(self, k: int, start: int, stop: int, textures: np.ndarray, rays: int) -> None:
        self.out[start:stop] = textures
        if self._on_chunk is not None:
            self._on_chunk(k, start, stop, textures, rays)


def _plan(n: int, recipe: Recipe, chunk_size: int, pending: Sequence[int] | None
          ) -> tuple[list[Chunk], list[Chunk]]:
    """(pre-pass chunks, final-pass chunks) of a frame of ``n`` particles: the final pass
    restricted to ``pending``; the pre-pass, whole, only when there is a final pass to feed."""
    chunks = enumerate_chunks(n, chunk_size)
    pre = chunks if recipe.gathers else []
    if pending is not None:
        want = {int(k) for k in pending}
        chunks = [c for c in chunks if c[0] in want]
    return (pre if chunks else []), chunks


def _particles(chunks: Sequence[Chunk]) -> int:
    return sum(e - s for _, s, e in chunks)


def _bake_frame(frame: Frame, recipe: Recipe, chunk_size: int, accel, on_chunk: OnChunk | None,
                pending: Sequence[int] | None, progress: Progress, k: int = 0) -> np.ndarray:
    pre, chunks = _plan(len(frame), recipe, chunk_size, pending)
    sink = _ArraySink(len(frame), recipe.resolution, pre, on_chunk)
    if chunks:
        acc = accel if accel is not None else _accel.build(frame)
        run_chunks(acc, neighbours_for(acc, recipe.model), recipe, chunks, sink, progress, k)
    return sink.out


def bake_frame(frame: Frame, model: Model | Recipe, resolution: int = 16,
               samples: int | None = None, seed: int = 0, *, chunk_size: int = 4096,
               parametrization: str = "latlong", sampler: str = "sobol",
               estimator: str | None = None, prepass_samples: int | None = None,
               threads: int | None = None, progress: bool = False, accel=None,
               on_chunk: OnChunk | None = None,
               pending: Sequence[int] | None = None) -> np.ndarray:
    """Bake one frame in memory; returns (N, res, res) float32.

    ``model``: a :class:`Recipe`, or the model with the recipe's other fields as keyword
    arguments (see :func:`bake`). ``accel``: the frame's acceleration structure if already
    built. ``on_chunk(k, start, stop, textures, rays)`` is called as each chunk of the final
    pass completes; ``pending`` restricts the final pass to those chunk indices; chunks not
    baked are left as zeros. (The gather's pre-pass always covers the whole frame.)
    """
    recipe = recipe_of(model, resolution=resolution, samples=samples, seed=seed,
                       parametrization=parametrization, sampler=sampler, estimator=estimator,
                       prepass_samples=prepass_samples)
    pre, chunks = _plan(len(frame), recipe, chunk_size, pending)
    bar = Progress(_particles(pre) + _particles(chunks), progress)
    try:
        with _threads(threads if threads is not None else get_threads()):
            return _bake_frame(frame, recipe, chunk_size, accel, on_chunk, pending, bar)
    finally:
        bar.close()


def bake(scene: Scene | Frame, model: Model | Recipe, resolution: int = 16,
         samples: int | None = None, seed: int = 0, frames: Sequence[int] | None = None,
         progress: bool = True, *, chunk_size: int = 4096, parametrization: str = "latlong",
         sampler: str = "sobol", estimator: str | None = None,
         prepass_samples: int | None = None, threads: int | None = None) -> PLTs:
    """Bake precomputed luminance textures in memory.

    Parameters
    ----------
    scene : Scene or Frame
    model : a :class:`Recipe`, or AmbientOcclusion / DiffuseInterreflection with the
        recipe's other fields given here (they build the Recipe; with a Recipe, leave them
        at their defaults):
    resolution : texels per side (res x res textures)
    samples : samples per texel (default :data:`DEFAULT_SAMPLES` for the model and estimator;
        for the gather, those of the final pass)
    seed : key of the random numbers (same inputs and seed -> same bits)
    parametrization : "latlong" (DESIGN.md) or "equal-area"
    sampler : "sobol" (randomised Sobol' set per particle, default) or "random" (independent)
    estimator : DI only: "gather" (default: a (B-1)-bounce pre-pass, then one ray per sample
        and a texture lookup) or "path" (full paths); see :mod:`luxel.baking`
    prepass_samples : samples per texel of the gather's pre-pass (default 6)
    frames : frame indices to bake (default: frame 0 of a Scene)
    progress : show a progress bar (particles done, rays per second, time left)
    chunk_size : particles per unit of work (does not change the result)
    threads : threads to use (default: the current setting)

    Returns
    -------
    PLTs — ``textures`` (N, res, res) float32 for one frame, a list for several;
    ``params``: :meth:`Recipe.params`; ``frames``: the frame indices.

    To bake into a store with resume, use :func:`bake_to_store` or ``luxel bake``.
    """
    recipe = recipe_of(model, resolution=resolution, samples=samples, seed=seed,
                       parametrization=parametrization, sampler=sampler, estimator=estimator,
                       prepass_samples=prepass_samples)
    if isinstance(scene, Frame):
        scene = Scene(scene)
    ks = [0] if frames is None else [int(k) % len(scene) for k in frames]
    total = 0
    for k in ks:
        pre, chunks = _plan(len(scene[k]), recipe, chunk_size, None)
        total += _particles(pre) + _particles(chunks)
    bar = Progress(total, progress)
    try:
        with _threads(threads if threads is not None else get_threads()):
            texs = [_bake_frame(scene[k], recipe, chunk_size, None, None, None, bar, k)
                    for k in ks]
    finally:
        bar.close()
    return PLTs(texs[0] if len(texs) == 1 else texs, recipe.params(), tuple(ks))
