"""The bake: per-particle precomputed luminance textures (PLTs) by Monte Carlo integration.

``bake(scene, model)`` fills, for every particle of the chosen frames, a ``res x res``
texture of T = E / (pi L_ref) (see :mod:`luxel.baking.models`) in the parametrization of
DESIGN.md (lat-long, or equal-area). Work is split into chunks of particles; each chunk is a
pure function of (frame, acceleration structure, parameters, range), so the result is the
same bits for any thread count, chunk size or interruption; with a store, finished chunks
are written as they complete and a rerun continues where it stopped.

Two estimators for diffuse interreflection (``estimator=``):

* ``"gather"`` (default): T_B(x) = direct(x) + albedo E_w[T_{B-1}(y)]. A *pre-pass*
  path-traces the (B-1)-bounce textures of every particle with few samples
  (``prepass_samples``), rounded to float16; the final pass then traces one nearest-hit
  ray per sample and looks the hit point up bilinearly in the pre-pass texture of the
  sphere it hit. At 3 bounces and the default counts that is 37 rays per texel against the
  path tracer's 140 (measured on the 0.5M block), with less noise (docs/bake.md).
* ``"path"``: every sample follows one path of up to B reflections (next-event estimation
  of the sun at every vertex). No interpolation; the validation estimator.

With 0 bounces both are the same single ray per sample (no pre-pass), recorded as "path"
with AO's default sample count.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numba
import numpy as np

from .. import accel as _accel
from .._rng import hash_key
from .._sphere import PARAMETRIZATIONS
from ..accel._neighbours import Neighbours, build_neighbours, empty_neighbours
from ..config import get_threads, threads as _threads
from ..scene import Frame, Scene
from ._kernels import SAMPLER_RANDOM, SAMPLER_SOBOL, ao_chunk, di_chunk, gather_chunk
from ._sampling import sobol_table
from .models import AmbientOcclusion, BakeError, DiffuseInterreflection, Model, Sun, model_from_dict

__all__ = ["bake", "bake_frame", "PLTs", "AmbientOcclusion", "DiffuseInterreflection", "Sun",
           "BakeError", "DEFAULT_SAMPLES", "ESTIMATORS", "model_from_dict"]

#: Samples per texel when ``samples=None`` (and ``prepass_samples=None``): the smallest
#: counts whose RMSE against a high-sample reference is no worse than 49 independent
#: uniformly random samples per texel, measured by ``bench/bench_bake.py`` on the 0.5M
#: cracked block (300 particles, 3 seeds; docs/bake.md): AO meets the bar at 22 (20 misses
#: by 2%); the gather (3 bounces) at 6 pre-pass + 20 final samples ((6, 16) and (4, 24)
#: miss); the path tracer, whose later bounces are not stratified, at ~36 (40 kept).
DEFAULT_SAMPLES = {"ao": 22, "di": 40, "di-gather": 20}
DEFAULT_PREPASS_SAMPLES = 6
ESTIMATORS = ("gather", "path")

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


@dataclass(frozen=True)
class Recipe:
    """Everything that determines a bake's bits besides the scene (validated by ``_check``).

    ``estimator`` is None for AO; ``prepass_samples`` is None unless the gather runs a
    pre-pass (DI with >= 1 bounce).
    """

    model: Model
    resolution: int
    samples: int
    seed: int
    parametrization: str
    sampler: str
    estimator: str | None
    prepass_samples: int | None

    @property
    def gathers(self) -> bool:
        """True when the bake is a pre-pass plus a gather pass."""
        return self.prepass_samples is not None

    def prepass(self) -> "Recipe":
        """The pre-pass: the (B-1)-bounce path-traced bake, with its own random numbers."""
        m = self.model
        prev = DiffuseInterreflection(m.bounces - 1, m.albedo, m.sky, m.sun)  # type: ignore[union-attr]
        seed = int(hash_key(self.seed, 1, 0x50524550, 0)) & (2**63 - 1)
        return Recipe(prev, self.resolution, int(self.prepass_samples), seed,  # type: ignore[arg-type]
                      self.parametrization, self.sampler, "path", None)

    def params(self) -> dict:
        """The bake's parameters as written into PLTs and stores (flat: the model's own
        fields first, "model": "ao"|"di", ..., then the sampling)."""
        from .. import __version__

        d = {**self.model.to_dict(), "resolution": self.resolution, "samples": self.samples,
             "seed": self.seed, "parametrization": self.parametrization,
             "sampler": self.sampler}
        if self.estimator is not None:
            d["estimator"] = self.estimator
            if self.estimator == "gather":
                d["prepass_samples"] = self.prepass_samples
        d["luxel_version"] = __version__
        return d


def _count(name: str, v) -> int:
    if int(v) != v or not 1 <= v <= 1 << 20:
        raise BakeError(f"{name} must be an integer in 1..{1 << 20}, got {v}")
    return int(v)


def _check(model: Model, resolution: int, samples: int | None, seed: int,
           parametrization: str, sampler: str, estimator: str | None = None,
           prepass_samples: int | None = None) -> Recipe:
    if not isinstance(model, (AmbientOcclusion, DiffuseInterreflection)):
        raise BakeError(f"model must be AmbientOcclusion or DiffuseInterreflection, got {model!r}")
    if int(resolution) != resolution or not 2 <= resolution <= 256:
        raise BakeError(f"resolution must be an integer in 2..256, got {resolution}")
    if int(seed) != seed or not 0 <= seed < 2**63:
        raise BakeError(f"seed must be a non-negative integer, got {seed}")
    if parametrization not in PARAMETRIZATIONS:
        raise BakeError(f"parametrization must be one of {list(PARAMETRIZATIONS)}, got {parametrization!r}")
    if sampler not in SAMPLERS:
        raise BakeError(f"sampler must be one of {list(SAMPLERS)}, got {sampler!r}")
    def recipe(s: int | None, default: int, est: str | None, pre: int | None = None) -> Recipe:
        s = default if s is None else _count("samples", s)
        return Recipe(model, int(resolution), s, int(seed), parametrization, sampler, est, pre)

    if isinstance(model, AmbientOcclusion):
        if estimator is not None:
            raise BakeError(f"estimator (--estimator) {estimator!r} is for diffuse "
                            "interreflection; ambient occlusion has a single estimator")
        if prepass_samples is not None:
            raise BakeError("prepass_samples (--prepass-samples) is for diffuse "
                            "interreflection (the gather)")
        return recipe(samples, DEFAULT_SAMPLES["ao"], None)
    est = "gather" if estimator is None else estimator
    if est not in ESTIMATORS:
        raise BakeError(f"estimator must be one of {list(ESTIMATORS)}, got {estimator!r}")
    if model.bounces == 0:
        # Both estimators are then the same single ray per sample (AO with unlimited
        # distance, plus the sun): one spelling, so that either resumes the other, and AO's
        # sample count, which is what meets the bar for that estimator.
        if prepass_samples is not None:
            raise BakeError("bounces=0 has no pre-pass (a single ray per sample); leave "
                            "prepass_samples (--prepass-samples) out")
        return recipe(samples, DEFAULT_SAMPLES["ao"], "path")
    if est == "path":
        if prepass_samples is not None:
            raise BakeError("prepass_samples (--prepass-samples) is for the gather estimator")
        return recipe(samples, DEFAULT_SAMPLES["di"], est)
    if model.scale() > float(np.finfo(np.float16).max):
        raise BakeError(f"T can reach {model.scale():g} with this sun and sky, beyond the "
                        "float16 range of the gather's pre-pass; use estimator='path' "
                        "(--estimator path) or a brighter sky")
    pre = (DEFAULT_PREPASS_SAMPLES if prepass_samples is None
           else _count("prepass_samples", prepass_samples))
    return recipe(samples, DEFAULT_SAMPLES["di-gather"], est, pre)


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
    """Path-traced textures (stop-start, res, res) float32 of particles [start, stop) and
    the ray count (AO, DI with ``estimator="path"``, the gather's pre-pass).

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
    sky, sun, sun_term = _light(model)
    with numba.parallel_chunksize(PARALLEL_CHUNK):
        di_chunk(acc, nb.start, nb.items, nb.dx, nb.dy, nb.dz, nb.r, nb.complete, nb.reach, start,
                 stop, resolution, resolution, param, samples, seed, smp,
                 model.bounces, model.albedo, sky, sun, sun_term, table, out, rays)
    return out, int(rays.sum())


def _light(model: DiffuseInterreflection) -> tuple[float, np.ndarray, float]:
    """(sky / L_ref, sun direction (3,), E_sun / (pi L_ref) or 0) for the kernels."""
    sun = np.asarray(model.sun.direction if model.sun else (0.0, 0.0, 1.0), np.float64)
    sun_term = model.sun.irradiance / (math.pi * model.l_ref) if model.sun else 0.0
    return model.sky / model.l_ref, sun, sun_term


def gather_chunk_textures(acc, model: DiffuseInterreflection, start: int, stop: int,
                          resolution: int, samples: int, seed: int, prev: np.ndarray,
                          parametrization: str = "latlong", sampler: str = "sobol",
                          neighbours: Neighbours | None = None) -> tuple[np.ndarray, int]:
    """The gather's final pass for particles [start, stop): textures (stop-start, res, res)
    float32 and the ray count.

    ``prev``: (N, res, res) float32, the (model.bounces - 1)-bounce textures of every
    particle of the frame (the pre-pass, as the store keeps it: float16 values). A pure
    function of its arguments, like :func:`bake_chunk`.
    """
    if prev.shape != (len(acc.radii), resolution, resolution) or prev.dtype != np.float32:
        raise BakeError(f"the pre-pass textures must be ({len(acc.radii)}, {resolution}, "
                        f"{resolution}) float32, got {prev.shape} {prev.dtype}")
    nb = neighbours if neighbours is not None else neighbours_for(acc, model)
    out = np.empty((stop - start, resolution, resolution), np.float32)
    rays = np.zeros(stop - start, np.int64)
    sky, sun, sun_term = _light(model)
    with numba.parallel_chunksize(PARALLEL_CHUNK):
        gather_chunk(acc, nb.start, nb.items, nb.dx, nb.dy, nb.dz, nb.r, nb.complete, nb.reach,
                     start, stop, resolution, resolution, PARAMETRIZATIONS[parametrization],
                     samples, seed, SAMPLERS[sampler], model.albedo, sky, sun, sun_term,
                     _table(samples), prev, out, rays)
    return out, int(rays.sum())


def recipe_chunk(acc, recipe: Recipe, start: int, stop: int, nb: Neighbours,
                 prev: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """One chunk of the recipe's final pass (``prev``: the pre-pass when it gathers)."""
    r = recipe
    if r.gathers:
        return gather_chunk_textures(acc, r.model, start, stop, r.resolution, r.samples,  # type: ignore[arg-type]
                                     r.seed, prev, r.parametrization, r.sampler, nb)
    return bake_chunk(acc, r.model, start, stop, r.resolution, r.samples, r.seed,
                      r.parametrization, r.sampler, nb)


def as_prepass(textures: np.ndarray) -> np.ndarray:
    """Pre-pass textures as the gather reads them: rounded to float16 (how the store keeps
    them, so that a resumed bake reads the same bits), as float32."""
    with np.errstate(under="ignore"):  # values below float16's range become 0, as stored
        return np.asarray(textures).astype(np.float16).astype(np.float32)


def bake_frame(frame: Frame, model: Model, resolution: int = 16, samples: int | None = None,
               seed: int = 0, *, chunk_size: int = 4096, parametrization: str = "latlong",
               sampler: str = "sobol", estimator: str | None = None,
               prepass_samples: int | None = None, threads: int | None = None,
               progress: bool = False, accel=None, on_chunk=None,
               pending: Sequence[int] | None = None) -> np.ndarray:
    """Bake one frame in memory; returns (N, res, res) float32.

    ``on_chunk(k, start, stop, textures, rays)`` is called as each chunk of the final pass
    completes; ``pending`` restricts the final pass to those chunk indices; chunks not baked
    are left as zeros. (The gather's pre-pass always covers the whole frame.)
    """
    recipe = _check(model, resolution, samples, seed, parametrization, sampler, estimator,
                    prepass_samples)
    n = len(frame)
    acc = accel if accel is not None else _accel.build(frame)
    nb = neighbours_for(acc, model)
    chunks = enumerate_chunks(n, chunk_size)
    pre_chunks = chunks if recipe.gathers else []
    if pending is not None:
        want = set(int(k) for k in pending)
        chunks = [c for c in chunks if c[0] in want]
    if not chunks:
        pre_chunks = []
    out = np.zeros((n, resolution, resolution), np.float32)
    bar = _bar(sum(c[2] - c[1] for c in pre_chunks + chunks), progress,
               "bake pre-pass" if pre_chunks else "bake")
    t0 = time.perf_counter()
    total_rays = 0

    def tick(e_s: int, nr: int) -> None:
        nonlocal total_rays
        total_rays += nr
        if bar is not None:
            dt = max(time.perf_counter() - t0, 1e-9)
            bar.set_postfix_str(f"{total_rays / dt / 1e6:.1f} Mrays/s", refresh=False)
            bar.update(e_s)

    try:
        with _threads(threads if threads is not None else get_threads()):
            prev = None
            if pre_chunks:
                pre = recipe.prepass()
                prev = np.zeros((n, resolution, resolution), np.float32)
                for _k, s, e in pre_chunks:
                    tex, nr = recipe_chunk(acc, pre, s, e, nb)
                    prev[s:e] = as_prepass(tex)
                    tick(e - s, nr)
                if bar is not None:
                    bar.set_description_str("bake", refresh=False)
            for k, s, e in chunks:
                tex, nr = recipe_chunk(acc, recipe, s, e, nb, prev)
                out[s:e] = tex
                if on_chunk is not None:
                    on_chunk(k, s, e, tex, nr)
                tick(e - s, nr)
    finally:
        if bar is not None:
            bar.close()
    return out


def enumerate_chunks(n: int, chunk_size: int) -> list[tuple[int, int, int]]:
    """(k, start, stop) of the chunks of ``n`` particles."""
    return [(k, s, min(s + chunk_size, n)) for k, s in enumerate(range(0, n, chunk_size))]


def _bar(total: int, progress: bool, desc: str = "bake"):
    if not progress:
        return None
    import sys

    from tqdm import tqdm

    return tqdm(total=total, unit="particle", unit_scale=True, desc=desc, file=sys.stderr,
                dynamic_ncols=True, smoothing=0.1)


def bake(scene: Scene | Frame, model: Model, resolution: int = 16, samples: int | None = None,
         seed: int = 0, frames: Sequence[int] | None = None, progress: bool = True, *,
         chunk_size: int = 4096, parametrization: str = "latlong", sampler: str = "sobol",
         estimator: str | None = None, prepass_samples: int | None = None,
         threads: int | None = None) -> PLTs:
    """Bake precomputed luminance textures in memory.

    Parameters
    ----------
    scene : Scene or Frame
    model : AmbientOcclusion or DiffuseInterreflection
    resolution : texels per side (res x res textures)
    samples : samples per texel (default :data:`DEFAULT_SAMPLES` for the model and estimator;
        for the gather, those of the final pass)
    seed : key of the random numbers (same inputs and seed -> same bits)
    frames : frame indices to bake (default: frame 0 of a Scene)
    progress : show a progress bar (particles done, rays per second, time left)
    chunk_size : particles per unit of work
    parametrization : "latlong" (DESIGN.md) or "equal-area"
    sampler : "sobol" (randomised Sobol' set per particle, default) or "random" (independent)
    estimator : DI only: "gather" (default: a (B-1)-bounce pre-pass, then one ray per sample
        and a texture lookup) or "path" (full paths); see the module docstring
    prepass_samples : samples per texel of the gather's pre-pass (default 6)
    threads : threads to use (default: the current setting)

    Returns
    -------
    PLTs — ``textures`` (N, res, res) float32 for one frame, a list for several.

    To bake into a store with resume, use :func:`bake_to_store` or ``luxel bake``.
    """
    recipe = _check(model, resolution, samples, seed, parametrization, sampler, estimator,
                    prepass_samples)
    if isinstance(scene, Frame):
        scene = Scene(scene)
    ks = [0] if frames is None else [int(k) % len(scene) for k in frames]
    texs = [bake_frame(scene[k], model, resolution, recipe.samples, seed, chunk_size=chunk_size,
                       parametrization=parametrization, sampler=sampler,
                       estimator=recipe.estimator, prepass_samples=recipe.prepass_samples,
                       threads=threads, progress=progress) for k in ks]
    return PLTs(texs[0] if len(texs) == 1 else texs, recipe.params(), tuple(ks))


from ._driver import CHUNK_SIZE, bake_to_store, prepare_store  # noqa: E402  (needs bake_chunk)

__all__ += ["bake_to_store", "prepare_store", "CHUNK_SIZE", "gather_chunk_textures", "Recipe"]


from .._lazy import lazy_submodules as _lazy_submodules  # noqa: E402

__getattr__ = _lazy_submodules(globals())
