"""The bake's unit of work and its one loop.

A chunk is a pure function of (acceleration structure, neighbour lists, :class:`Recipe`,
particle range[, the pre-pass textures]): :func:`chunk_textures`. :func:`run_chunks` is the
one loop over chunks that the in-memory bake and the store bake share: the gather's pre-pass
first, then the final pass, each chunk handed to a :class:`Sink` (an array in memory, or the
store's writer) and counted by one :class:`Progress` bar. An executor that spreads chunks
over processes or a cluster calls :func:`chunk_textures` with the same arguments.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence
from typing import Protocol

import numba
import numpy as np

from .._sampling import sobol_table
from .._sphere import PARAMETRIZATIONS
from ..accel._neighbours import Neighbours, build_neighbours, empty_neighbours
from ..errors import BakeError
from ._ao_split import ao_split_chunk
from ._buried import LAMBDA, LAMBDA_PER_SAMPLE
from ._kernels import (SAMPLER_RANDOM, SAMPLER_SOBOL, Light, Sampling, ao_chunk, di_chunk,
                       gather_chunk)
from .models import AmbientOcclusion, DiffuseInterreflection, Model
from .recipe import Recipe
from .walk import AOLists, ao_lists, ao_walk

__all__ = ["Chunk", "PARALLEL_CHUNK", "NEIGHBOUR_REACH", "Progress", "Sink", "as_prepass",
           "bake_chunk", "bake_one", "chunk_textures", "di_particle_counts",
           "enumerate_chunks", "fit_weight", "gather_chunk_textures", "max_count",
           "neighbours_for", "overlapping", "particle_counts", "particle_denoise",
           "recipe_chunk", "run_chunks"]

#: A chunk: (index k, first particle, one past the last).
Chunk = tuple[int, int, int]

SAMPLERS = {"sobol": SAMPLER_SOBOL, "random": SAMPLER_RANDOM}

#: Particles handed to a thread at a time: dynamic scheduling, because a particle on the
#: surface costs several times one deep inside (static halves measured 1.45x on 2 threads).
PARALLEL_CHUNK = 8

#: Neighbour-list reach per model, in mean radii (bench: AO is fastest with short lists that
#: stop most rays early; DI's nearest-hit queries with lists that settle more hits exactly).
NEIGHBOUR_REACH = {"ao": 1.0, "di": 2.0}

_TABLES: dict[int, np.ndarray] = {}


def _table(samples: int) -> np.ndarray:
    t = _TABLES.get(samples)
    if t is None:
        t = _TABLES[samples] = sobol_table(samples)
    return t


def neighbours_for(acc, model: Model | None = None) -> Neighbours | AOLists:
    """Neighbour lists for the bake's secondary rays; empty lists when they cannot help
    (very disparate radii). For ambient occlusion an :class:`~luxel.baking.walk.AOLists`:
    the lists (the same fields) and the structure its escaping rays walk."""
    reach = NEIGHBOUR_REACH[model.name] if model is not None else 1.0
    nb = build_neighbours(acc.centers, acc.radii, reach * float(np.mean(acc.radii)))
    nb = nb if nb is not None else empty_neighbours(len(acc.radii))
    # AO's rays that no neighbour stops walk a structure of their own (walk.py), built once
    # per frame with the lists; the same bits as walking acc.
    return ao_lists(acc, nb) if isinstance(model, AmbientOcclusion) else nb


def overlapping(acc, nb: Neighbours, start: int, stop: int) -> np.ndarray:
    """(stop-start,) bool: particles [start, stop) that overlap a sphere of their neighbour
    list (centres closer than the sum of the radii): those whose surface is partly buried."""
    s0, s1 = int(nb.start[start]), int(nb.start[stop])
    d2 = nb.dx[s0:s1] ** 2 + nb.dy[s0:s1] ** 2 + nb.dz[s0:s1] ** 2
    k = np.diff(np.asarray(nb.start[start:stop + 1], np.int64))
    rp = np.repeat(np.asarray(acc.radii[start:stop], np.float64), k)
    hit = d2 < (rp + nb.r[s0:s1]) ** 2
    out = np.zeros(stop - start, bool)
    np.logical_or.at(out, np.repeat(np.arange(stop - start), k), hit)
    return out


def particle_counts(acc, nb: Neighbours, recipe: Recipe, start: int, stop: int) -> np.ndarray:
    """Samples per texel of particles [start, stop), (stop-start,) int64, by the recipe's
    ``counts`` rule. "uniform": every particle ``recipe.samples``. "neighbours", with S =
    ``recipe.samples`` and k the length of the particle's AO neighbour list (spheres within
    one mean radius of its surface: :func:`neighbours_for`):

    * k >= 6: ceil(2S/3) (16 at S = 24), or ceil(5S/6) (20), not shrunk, for a particle
      that overlaps a neighbour;
    * 3 <= k <= 5: ceil(5S/6) (20), or ceil(7S/6) (28), not shrunk, if it overlaps one;
    * k < 3: S (24), shrunk whether it overlaps a neighbour or not.

    Under the split estimator (``recipe.ao_estimator == "split"``, the default since session
    9, S = 8): k < 3: S (8); 3 <= k <= 5: ceil(5S/4) (10); k >= 6: 2S (16), a particle that
    overlaps a neighbour and has k >= 6 not shrunk (:func:`particle_denoise`; with 3-5, e.g.
    in an overlapping gas, it is shrunk like the others: gas 0.848 -> 0.878 of the bar at 9.3
    instead of 11.8 samples per texel; issue 13's lattices and molecules have k >= 6
    everywhere). (Powers of two suit
    the Sobol' nets: at S = 7 the gas and the mixture missed the bar, 1.006 and 0.999, where 8
    gives 0.85 and 0.87.) The split estimator
    pools the far light over 3x3 texels and integrates a few neighbours' caps exactly, which
    gives sparse particles most of their precision for free; dense ones, whose light is
    mostly near caps that overlap, gain less (docs/baking.md, "The split estimator").

    Shrinking a partly buried particle with many neighbours (a packing, a molecule) made the
    light away from its intersection curves darker (issue 13: :func:`particle_denoise`), so
    those take the counts that meet the quality bar with plain means; a partly buried
    particle with few neighbours (a pair, a gas) is shrunk like any other. A pure function of
    the scene and the recipe (no sample decides it), so every texel stays an unbiased mean
    before the shrinkage and a chunk's bits do not depend on threads, chunking or
    interruption. Where no lists are built (radii more than 4x the median apart) every
    particle counts as isolated: S."""
    s = recipe.samples
    out = np.full(stop - start, s, np.int64)
    if recipe.counts == "neighbours" and recipe.ao_estimator == "split":
        k = np.diff(np.asarray(nb.start[start:stop + 1], np.int64))
        out[k >= 3] = -(-5 * s // 4)
        out[k >= 6] = 2 * s
    elif recipe.counts == "neighbours":
        k = np.diff(np.asarray(nb.start[start:stop + 1], np.int64))
        ov = overlapping(acc, nb, start, stop)
        out[k >= 3] = -(-5 * s // 6)
        out[k >= 6] = -(-2 * s // 3)
        out[ov & (k >= 3)] = -(-7 * s // 6)
        out[ov & (k >= 6)] = -(-5 * s // 6)
    return out


#: The split estimator integrates the near caps exactly for a particle with a neighbour within
#: this gap of its surface (in mean radii; 0: overlapping ones only), where a near cap is large
#: enough for its direction noise to matter (the exact integral costs ~110 ns per sample,
#: about a far ray's walk).
EXACT_GAP = 0.0


def particle_exact(acc, nb: Neighbours, start: int, stop: int) -> np.ndarray:
    """(stop-start,) bool: the particles [start, stop) whose near caps the split estimator
    integrates exactly where they are disjoint (``_ao_split``): those with a neighbour
    within :data:`EXACT_GAP` mean radii of their surface (the kernel also asks for at most
    ``_ao_split.EXACT_MAX`` neighbours). A pure function of the scene."""
    s0, s1 = int(nb.start[start]), int(nb.start[stop])
    d = np.sqrt(nb.dx[s0:s1] ** 2 + nb.dy[s0:s1] ** 2 + nb.dz[s0:s1] ** 2)
    k = np.diff(np.asarray(nb.start[start:stop + 1], np.int64))
    rp = np.repeat(np.asarray(acc.radii[start:stop], np.float64), k)
    gap = EXACT_GAP * float(np.mean(acc.radii, dtype=np.float64)) if len(acc.radii) else 0.0
    close = d - rp - nb.r[s0:s1] < gap
    out = np.zeros(stop - start, bool)
    np.logical_or.at(out, np.repeat(np.arange(stop - start), k), close)
    return out


def max_count(recipe: Recipe) -> int:
    """The most samples per texel :func:`particle_counts` (:func:`di_particle_counts`) gives
    any particle."""
    if recipe.counts == "overlaps":
        return -(-3 * recipe.samples // 2)
    if recipe.counts != "neighbours":
        return recipe.samples
    if recipe.ao_estimator == "split":
        return 2 * recipe.samples
    return -(-7 * recipe.samples // 6)


def di_particle_counts(acc, nb: Neighbours, recipe: Recipe, start: int,
                       stop: int) -> tuple[np.ndarray, np.ndarray]:
    """Diffuse interreflection: (samples per texel, shrinkage kappa) of particles [start,
    stop), each (stop-start,), int64 and float64, by the recipe's ``counts`` rule (for the
    gather's pre-pass, at its own count: ``Recipe.prepass``).

    "uniform": every particle ``recipe.samples`` and ``recipe.denoise``. "overlaps": a
    particle that overlaps a sphere of its neighbour list (:func:`overlapping`; every sphere
    that overlaps it is in the list) takes ceil(3S/2) samples, unshrunk (at the defaults
    6 + 20 and 41: the plain counts of before, which the overlapping scenes need); any other
    S, shrunk by ``recipe.denoise``. Measured on the quality suite (docs/baking.md): shrinking
    a partly buried particle moved the pair off the bar (6 + 12 everywhere, kappa 1: 1.28 x
    the bar; its texels next to the intersection curve keep their plain means, and the
    sunlit side of a nearly isolated sphere is smoother than the shrinkage's noise model
    assumes: 1.8-2.0 x with the sun), while particles clear of every other sphere meet it
    with 4 + 13 (gather) or 27 (path) samples shrunk. A pure function of the scene and the
    recipe: deterministic, thread and chunk independent; the first counts[p] points of the
    particle's Sobol' set are used, so before the shrinkage a particle's bits are those of a
    plain bake at its count. Where no lists are built every particle counts as clear of the
    others."""
    s = recipe.samples
    counts = np.full(stop - start, s, np.int64)
    kappa = np.full(stop - start, float(recipe.denoise), np.float64)
    if recipe.counts == "overlaps":
        ov = overlapping(acc, nb, start, stop)
        counts[ov] = -(-3 * s // 2)
        kappa[ov] = 0.0
    return counts, kappa


def particle_denoise(acc, nb: Neighbours, recipe: Recipe, start: int, stop: int) -> np.ndarray:
    """The shrinkage kappa of particles [start, stop), (stop-start,) float64: the recipe's
    ``denoise``, except 0, under the "neighbours" rule, for a particle that overlaps a
    neighbour and has 3 or more in its AO list (6 or more under the split estimator)
    (measured on issue 13's references: shrinking those made the light away from the
    intersection curves of a lattice 0.006 darker and the bias near them 0.003 brighter;
    docs/baking.md)."""
    out = np.full(stop - start, float(recipe.denoise), np.float64)
    if recipe.counts == "neighbours":
        k = np.diff(np.asarray(nb.start[start:stop + 1], np.int64))
        kmin = 6 if recipe.ao_estimator == "split" else 3  # see particle_counts
        out[overlapping(acc, nb, start, stop) & (k >= kmin)] = 0.0
    return out


def fit_weight(recipe: Recipe, counts: np.ndarray | None) -> np.ndarray | float:
    """The curvature weight lam of the refit of partly buried particles (``_buried``): per
    particle of ``counts`` (AO), else for the recipe's sample count.

    The plain estimator (``counts="uniform"``, ``denoise=0``: every recipe recorded before
    those fields existed) keeps ``LAMBDA`` whatever the count, so that its stores resume with
    their bits. Otherwise lam is ``LAMBDA_PER_SAMPLE`` x the particle's samples per texel: the
    penalty keeps the same weight relative to the data term (a sum over the samples) at every
    count, as at 256 samples, where ``LAMBDA`` was chosen; a fixed lam at 16-24 samples weighs
    the curvature ~10x more and flattens the rise of the light away from a crease (too bright
    there: docs/baking.md, "Overlapping spheres")."""
    if recipe.counts == "uniform" and recipe.denoise == 0.0 and recipe.ao_estimator != "split":
        return LAMBDA if counts is None else np.full(len(counts), LAMBDA, np.float64)
    if counts is None:
        return LAMBDA_PER_SAMPLE * recipe.samples
    return LAMBDA_PER_SAMPLE * counts.astype(np.float64)


def _sampling(recipe: Recipe) -> Sampling:
    r = recipe
    return Sampling(r.resolution, r.resolution, PARAMETRIZATIONS[r.parametrization],
                    r.samples, r.seed, SAMPLERS[r.sampler], _table(max_count(r)))


def _light(model: DiffuseInterreflection) -> Light:
    """The model's light for the kernels (sky / L_ref, sun direction, E_sun / (pi L_ref))."""
    sun = np.asarray(model.sun.direction if model.sun else (0.0, 0.0, 1.0), np.float64)
    sun_term = model.sun.irradiance / (math.pi * model.l_ref) if model.sun else 0.0
    return Light(model.bounces, model.albedo, model.sky / model.l_ref, sun, sun_term)


def chunk_textures(acc, recipe: Recipe, start: int, stop: int, nb: Neighbours | None = None,
                   prev: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """One chunk of the recipe's bake: textures (stop-start, res, res) float32 of particles
    [start, stop) and the number of rays traced.

    A pure function of its arguments. ``nb`` (from :func:`neighbours_for`, built once per
    frame) only makes it faster. ``prev``: for a recipe that gathers, (N, res, res) float32,
    the pre-pass textures of every particle of the frame (rounded to float16, as the store
    keeps them: :func:`as_prepass`), else BakeError; ``recipe.prepass()`` bakes them.
    """
    res = recipe.resolution
    nb = nb if nb is not None else neighbours_for(acc, recipe.model)
    out = np.empty((stop - start, res, res), np.float32)
    smp = _sampling(recipe)
    model = recipe.model
    if isinstance(model, AmbientOcclusion):
        md = math.inf if model.max_distance is None else model.max_distance
        counts = particle_counts(acc, nb, recipe, start, stop)
        lam = fit_weight(recipe, counts)
        kappa = particle_denoise(acc, nb, recipe, start, stop)
        # Lists built elsewhere (build_neighbours) walk what neighbours_for would (same bits).
        walk = nb.walk if isinstance(nb, AOLists) else ao_walk(acc)
        lists = nb.lists if isinstance(nb, AOLists) else nb
        with numba.parallel_chunksize(PARALLEL_CHUNK):
            if recipe.ao_estimator == "split":
                exact = particle_exact(acc, lists, start, stop)
                nrays = ao_split_chunk(walk, lists, start, stop, smp, md, out, counts, lam,
                                       kappa, exact)
            else:
                nrays = ao_chunk(walk, lists, start, stop, smp, md, out, counts, lam, kappa)
        return out, int(nrays)
    rays = np.zeros(stop - start, np.int64)
    light = _light(model)
    counts, kappa = di_particle_counts(acc, nb, recipe, start, stop)
    # Under the "overlaps" rule the particles that hold buried samples are sampled at the
    # plain estimator's counts, so their refit keeps its weight (measured on issue 13's
    # references: the weight per sample made the pair's sunlit curve 0.011 dark).
    lam = (np.full(stop - start, LAMBDA, np.float64) if recipe.counts == "overlaps"
           else np.asarray(fit_weight(recipe, counts), np.float64))
    if recipe.gathers:
        if prev is None:
            raise BakeError("a recipe that gathers needs its pre-pass textures (prev)")
        if prev.shape != (len(acc.radii), res, res) or prev.dtype != np.float32:
            raise BakeError(f"the pre-pass textures must be ({len(acc.radii)}, {res}, {res}) "
                            f"float32, got {prev.shape} {prev.dtype}")
        with numba.parallel_chunksize(PARALLEL_CHUNK):
            gather_chunk(acc, nb, start, stop, smp, light, prev, out, rays, counts, lam, kappa,
                         float(model.scale()))
    else:
        with numba.parallel_chunksize(PARALLEL_CHUNK):
            di_chunk(acc, nb, start, stop, smp, light, out, rays, counts, lam, kappa,
                     float(model.scale()))
    return out, int(rays.sum())


#: The 0.2 name of :func:`chunk_textures` (benchmarks use it).
recipe_chunk = chunk_textures


def bake_chunk(acc, model: Model, start: int, stop: int, resolution: int, samples: int,
               seed: int, parametrization: str = "latlong", sampler: str = "sobol",
               neighbours: Neighbours | None = None) -> tuple[np.ndarray, int]:
    """Path-traced textures (stop-start, res, res) float32 of particles [start, stop) and
    the ray count (AO, DI with ``estimator="path"``): :func:`chunk_textures` of that recipe."""
    est = "path" if isinstance(model, DiffuseInterreflection) else None
    r = Recipe(model, resolution, samples, est, None, seed, parametrization, sampler)
    return chunk_textures(acc, r, start, stop, neighbours)


def gather_chunk_textures(acc, model: DiffuseInterreflection, start: int, stop: int,
                          resolution: int, samples: int, seed: int, prev: np.ndarray,
                          parametrization: str = "latlong", sampler: str = "sobol",
                          neighbours: Neighbours | None = None) -> tuple[np.ndarray, int]:
    """The gather's final pass for particles [start, stop): textures (stop-start, res, res)
    float32 and the ray count, from ``prev`` (N, res, res) float32, the (B-1)-bounce
    textures of every particle: :func:`chunk_textures` of that recipe."""
    r = Recipe(model, resolution, samples, "gather", None, seed, parametrization, sampler)
    return chunk_textures(acc, r, start, stop, neighbours, prev)


def as_prepass(textures: np.ndarray) -> np.ndarray:
    """Pre-pass textures as the gather reads them: rounded to float16 (how the store keeps
    them, so that a resumed bake reads the same bits), as float32."""
    with np.errstate(under="ignore"):  # values below float16's range become 0, as stored
        return np.asarray(textures).astype(np.float16).astype(np.float32)


def enumerate_chunks(n: int, chunk_size: int) -> list[Chunk]:
    """(k, start, stop) of the chunks of ``n`` particles."""
    return [(k, s, min(s + chunk_size, n)) for k, s in enumerate(range(0, n, chunk_size))]


class Sink(Protocol):
    """Where :func:`run_chunks` puts finished chunks (an array, or a store's writer)."""

    def prepass_pending(self) -> Sequence[Chunk]:
        """The pre-pass chunks still to bake."""

    def write_prepass(self, k: int, start: int, stop: int, textures: np.ndarray) -> None:
        """Keep pre-pass chunk ``k``: (stop-start, res, res) float32."""

    def read_prepass(self) -> np.ndarray:
        """The whole pre-pass as the gather reads it, (N, res, res) float32 of float16 values."""

    def write(self, k: int, start: int, stop: int, textures: np.ndarray, rays: int) -> None:
        """Keep final-pass chunk ``k``: (stop-start, res, res) float32."""


class Progress:
    """One progress bar (on stderr) over the particles of both passes of every frame:
    particles done, rays per second, time left. ``enabled=False``: counts rays only."""

    def __init__(self, total: int, enabled: bool, desc: str = "bake") -> None:
        self.rays = 0
        self._t0 = time.perf_counter()
        self._bar = None
        if enabled and total > 0:
            from tqdm import tqdm

            self._bar = tqdm(total=total, unit="particle", unit_scale=True, desc=desc,
                             file=sys.stderr, dynamic_ncols=True, smoothing=0.05)

    def tick(self, what: str, frame: int, particles: int, rays: int) -> None:
        """``particles`` more done (with ``rays`` rays) in pass ``what`` of ``frame``."""
        self.rays += rays
        if self._bar is not None:
            dt = max(time.perf_counter() - self._t0, 1e-9)
            self._bar.set_description_str(what, refresh=False)
            self._bar.set_postfix_str(f"frame {frame}, {self.rays / dt / 1e6:.1f} Mrays/s",
                                      refresh=False)
            self._bar.update(particles)

    @property
    def seconds(self) -> float:
        """Seconds since the bar was made."""
        return time.perf_counter() - self._t0

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def run_chunks(acc, nb: Neighbours, recipe: Recipe, pending: Sequence[Chunk], sink: Sink,
               progress: Progress, frame: int = 0) -> int:
    """Bake the chunks ``pending`` of one frame into ``sink``: for a recipe that gathers,
    first the pre-pass chunks the sink still lacks, then, from the pre-pass as the sink
    gives it back, the final pass. Returns the number of final-pass chunks baked.

    Chunks run one after the other, each parallel over its particles; the result does not
    depend on the order, on which chunks already were done, or on the thread count.
    """
    if not pending:
        return 0
    prev = None
    if recipe.gathers:
        for k, s, e in sink.prepass_pending():
            nr = bake_one(acc, nb, recipe, True, (k, s, e), sink)
            progress.tick("bake pre-pass", frame, e - s, nr)
        # Read back what the sink holds (float16 values), so that a resumed bake and an
        # uninterrupted one read the same bits.
        prev = sink.read_prepass()
    for k, s, e in pending:
        nr = bake_one(acc, nb, recipe, False, (k, s, e), sink, prev)
        progress.tick("bake", frame, e - s, nr)
    return len(pending)


def bake_one(acc, nb: Neighbours, recipe: Recipe, prepass: bool, chunk: Chunk, sink: Sink,
             prev: np.ndarray | None = None) -> int:
    """Bake one chunk (k, start, stop) of a pass into ``sink`` and return its ray count: the
    pre-pass chunk (``prepass=True``) or the final-pass chunk, from ``prev`` (the whole
    pre-pass, as ``sink.read_prepass()`` gives it) for a recipe that gathers. The body of
    :func:`run_chunks`' loop, and the task a cluster worker runs (luxel.baking.cluster)."""
    k, s, e = chunk
    if prepass:
        tex, nr = chunk_textures(acc, recipe.prepass(), s, e, nb)
        sink.write_prepass(k, s, e, tex)
    else:
        tex, nr = chunk_textures(acc, recipe, s, e, nb, prev)
        sink.write(k, s, e, tex, nr)
    return nr
