"""The bake: per-particle precomputed luminance textures (PLTs) by Monte Carlo path tracing.

``bake(scene, model)`` fills, for every particle of the chosen frames, a ``res x res``
texture of T = E / (pi L_ref) (see :mod:`luxel.bake.models`) in the parametrization of
DESIGN.md (lat-long, or equal-area). Work is split into chunks of particles; each chunk is a
pure function of (frame, acceleration structure, parameters, range), so the result is the
same bits for any thread count, chunk size or interruption; with a store, finished chunks
are written as they complete and a rerun continues where it stopped.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numba
import numpy as np

from .. import accel as _accel
from .._sphere import PARAMETRIZATIONS
from ..accel._neighbours import Neighbours, build_neighbours, empty_neighbours
from ..config import get_threads, threads as _threads
from ..scene import Frame, Scene
from ._kernels import SAMPLER_RANDOM, SAMPLER_SOBOL, ao_chunk, di_chunk
from ._sampling import sobol_table
from .models import AmbientOcclusion, BakeError, DiffuseInterreflection, Model, Sun, model_from_dict

__all__ = ["bake", "bake_frame", "PLTs", "AmbientOcclusion", "DiffuseInterreflection", "Sun",
           "BakeError", "DEFAULT_SAMPLES", "model_from_dict"]

#: Samples per texel by model when ``samples=None``: the smallest counts whose RMSE against a
#: high-sample reference is no worse than 49 independent uniformly random samples per texel
#: (measured by bench/bench_bake.py on cracked blocks; see docs/bake.md): AO reaches the bar at
#: 20 and passes it with margin at 24; DI, whose later bounces are not stratified, at ~36.
DEFAULT_SAMPLES = {"ao": 24, "di": 40}

SAMPLERS = {"sobol": SAMPLER_SOBOL, "random": SAMPLER_RANDOM}


@dataclass(frozen=True)
class PLTs:
    """Baked textures with the parameters that made them.

    ``textures``: (N, res, res) float32 values of T for one frame, or a list of those (one per
    baked frame, N may differ) when several frames were baked; ``frames``: the frame indices;
    ``params``: everything that determines the bits (model, resolution, samples, seed,
    parametrization, sampler, luxel version).
    """

    textures: np.ndarray | list[np.ndarray]
    params: dict
    frames: tuple[int, ...] = field(default=(0,))

    def frame(self, k: int) -> np.ndarray:
        """(N, res, res) textures of scene frame ``k``."""
        if k not in self.frames:
            raise BakeError(f"frame {k} was not baked (baked: {list(self.frames)})")
        if isinstance(self.textures, list):
            return self.textures[self.frames.index(k)]
        return self.textures


def _params(model: Model, resolution: int, samples: int, seed: int, parametrization: str,
            sampler: str) -> dict:
    from .. import __version__

    # Flat: the model's own fields first ("model": "ao"|"di", ...), then the sampling.
    return {**model.to_dict(), "resolution": resolution, "samples": samples,
            "seed": seed, "parametrization": parametrization, "sampler": sampler,
            "luxel_version": __version__}


def _check(model: Model, resolution: int, samples: int | None, seed: int,
           parametrization: str, sampler: str) -> int:
    if not isinstance(model, (AmbientOcclusion, DiffuseInterreflection)):
        raise BakeError(f"model must be AmbientOcclusion or DiffuseInterreflection, got {model!r}")
    if int(resolution) != resolution or not 2 <= resolution <= 256:
        raise BakeError(f"resolution must be an integer in 2..256, got {resolution}")
    if samples is None:
        samples = DEFAULT_SAMPLES[model.name]
    if int(samples) != samples or not 1 <= samples <= 1 << 20:
        raise BakeError(f"samples must be an integer in 1..{1 << 20}, got {samples}")
    if int(seed) != seed or not 0 <= seed < 2**63:
        raise BakeError(f"seed must be a non-negative integer, got {seed}")
    if parametrization not in PARAMETRIZATIONS:
        raise BakeError(f"parametrization must be one of {list(PARAMETRIZATIONS)}, got {parametrization!r}")
    if sampler not in SAMPLERS:
        raise BakeError(f"sampler must be one of {list(SAMPLERS)}, got {sampler!r}")
    return int(samples)


#: Particles handed to a thread at a time: dynamic scheduling, because a particle on the
#: surface costs several times one deep inside (static halves measured 1.45x on 2 threads).
PARALLEL_CHUNK = 8

_TABLES: dict[int, np.ndarray] = {}


def _table(samples: int) -> np.ndarray:
    t = _TABLES.get(samples)
    if t is None:
        t = _TABLES[samples] = sobol_table(samples)
    return t


#: Neighbour-list reach per model, in mean radii (bench: AO is fastest with short lists that
#: stop most rays early; DI's nearest-hit queries with lists that settle more hits exactly).
NEIGHBOUR_REACH = {"ao": 1.0, "di": 2.0}


def neighbours_for(acc, model: Model | None = None) -> Neighbours:
    """Neighbour lists for the bake's secondary rays; empty lists when they cannot help
    (very disparate radii)."""
    reach = NEIGHBOUR_REACH[model.name] if model is not None else 1.0
    nb = build_neighbours(acc.centers, acc.radii, reach * float(np.mean(acc.radii)))
    return nb if nb is not None else empty_neighbours(len(acc.radii))


def bake_chunk(acc, model: Model, start: int, stop: int, resolution: int, samples: int,
               seed: int, parametrization: str = "latlong", sampler: str = "sobol",
               neighbours: Neighbours | None = None) -> tuple[np.ndarray, int]:
    """Textures (stop-start, res, res) float32 of particles [start, stop) and the ray count.

    A pure function of its arguments (the unit of work of the bake driver and of any
    executor that distributes chunks). ``neighbours`` (from :func:`neighbours_for`, built
    once per frame) only makes it faster.
    """
    nb = neighbours if neighbours is not None else neighbours_for(acc, model)
    out = np.empty((stop - start, resolution, resolution), np.float32)
    table = _table(samples)
    param = PARAMETRIZATIONS[parametrization]
    smp = SAMPLERS[sampler]
    if isinstance(model, AmbientOcclusion):
        md = math.inf if model.max_distance is None else model.max_distance
        with numba.parallel_chunksize(PARALLEL_CHUNK):
            nrays = ao_chunk(acc, nb.start, nb.dx, nb.dy, nb.dz, nb.r, start, stop, resolution,
                             resolution, param, samples, seed, smp, md, table, out)
        return out, int(nrays)
    rays = np.zeros(stop - start, np.int64)
    l_ref = model.l_ref
    sun = np.asarray(model.sun.direction if model.sun else (0.0, 0.0, 1.0), np.float64)
    sun_term = model.sun.irradiance / (math.pi * l_ref) if model.sun else 0.0
    with numba.parallel_chunksize(PARALLEL_CHUNK):
        di_chunk(acc, nb.start, nb.items, nb.dx, nb.dy, nb.dz, nb.r, nb.complete, nb.reach, start,
                 stop, resolution, resolution, param, samples, seed, smp,
                 model.bounces, model.albedo, model.sky / l_ref, sun, sun_term, table, out, rays)
    return out, int(rays.sum())


def bake_frame(frame: Frame, model: Model, resolution: int = 16, samples: int | None = None,
               seed: int = 0, *, chunk_size: int = 4096, parametrization: str = "latlong",
               sampler: str = "sobol", threads: int | None = None, progress: bool = False,
               accel=None, on_chunk=None, pending: Sequence[int] | None = None
               ) -> np.ndarray:
    """Bake one frame in memory; returns (N, res, res) float32.

    ``on_chunk(k, start, stop, textures, rays)`` is called as each chunk completes (the
    store writer); ``pending`` restricts the work to those chunk indices (resume); chunks
    not baked are left as zeros.
    """
    samples = _check(model, resolution, samples, seed, parametrization, sampler)
    n = len(frame)
    acc = accel if accel is not None else _accel.build(frame)
    nb = neighbours_for(acc, model)
    chunks = [(k, s, min(s + chunk_size, n)) for k, s in enumerate(range(0, n, chunk_size))]
    if pending is not None:
        want = set(int(k) for k in pending)
        chunks = [c for c in chunks if c[0] in want]
    out = np.zeros((n, resolution, resolution), np.float32)
    bar = _bar(sum(c[2] - c[1] for c in chunks), progress)
    t0 = time.perf_counter()
    total_rays = 0
    try:
        with _threads(threads if threads is not None else get_threads()):
            for k, s, e in chunks:
                tex, nr = bake_chunk(acc, model, s, e, resolution, samples, seed,
                                     parametrization, sampler, nb)
                out[s:e] = tex
                total_rays += nr
                if on_chunk is not None:
                    on_chunk(k, s, e, tex, nr)
                if bar is not None:
                    dt = max(time.perf_counter() - t0, 1e-9)
                    bar.set_postfix_str(f"{total_rays / dt / 1e6:.1f} Mrays/s", refresh=False)
                    bar.update(e - s)
    finally:
        if bar is not None:
            bar.close()
    return out


def _bar(total: int, progress: bool):
    if not progress:
        return None
    import sys

    from tqdm import tqdm

    return tqdm(total=total, unit="particle", unit_scale=True, desc="bake", file=sys.stderr,
                dynamic_ncols=True, smoothing=0.1)


def bake(scene: Scene | Frame, model: Model, resolution: int = 16, samples: int | None = None,
         seed: int = 0, frames: Sequence[int] | None = None, progress: bool = True, *,
         chunk_size: int = 4096, parametrization: str = "latlong", sampler: str = "sobol",
         threads: int | None = None) -> PLTs:
    """Bake precomputed luminance textures in memory.

    Parameters
    ----------
    scene : Scene or Frame
    model : AmbientOcclusion or DiffuseInterreflection
    resolution : texels per side (res x res textures)
    samples : samples per texel (default :data:`DEFAULT_SAMPLES` for the model)
    seed : key of the random numbers (same inputs and seed -> same bits)
    frames : frame indices to bake (default: frame 0 of a Scene)
    progress : show a progress bar (particles done, rays per second, time left)
    chunk_size : particles per unit of work
    parametrization : "latlong" (DESIGN.md) or "equal-area"
    sampler : "sobol" (randomised Sobol' set per particle, default) or "random" (independent)
    threads : threads to use (default: the current setting)

    Returns
    -------
    PLTs — ``textures`` (N, res, res) float32 for one frame, a list for several.

    To bake into a store with resume, use :func:`bake_to_store` or ``luxel bake``.
    """
    samples = _check(model, resolution, samples, seed, parametrization, sampler)
    if isinstance(scene, Frame):
        scene = Scene(scene)
    ks = [0] if frames is None else [int(k) % len(scene) for k in frames]
    texs = [bake_frame(scene[k], model, resolution, samples, seed, chunk_size=chunk_size,
                       parametrization=parametrization, sampler=sampler, threads=threads,
                       progress=progress) for k in ks]
    params = _params(model, resolution, samples, seed, parametrization, sampler)
    return PLTs(texs[0] if len(texs) == 1 else texs, params, tuple(ks))


from ._driver import CHUNK_SIZE, bake_to_store, prepare_store  # noqa: E402  (needs bake_chunk)

__all__ += ["bake_to_store", "prepare_store", "CHUNK_SIZE"]
