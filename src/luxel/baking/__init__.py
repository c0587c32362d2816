"""The bake: per-particle precomputed luminance textures (PLTs) by Monte Carlo integration.

``bake(scene, model)`` (or ``bake(scene, Recipe(model, ...))``) fills, for every particle of the chosen frames, a ``res x res``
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
  path tracer's 140 (measured on the 0.5M block), with less noise (docs/baking.md).
* ``"path"``: every sample follows one path of up to B reflections (next-event estimation
  of the sun at every vertex). No interpolation; the validation estimator.

With 0 bounces both are the same single ray per sample (no pre-pass), recorded as "path"
with AO's default sample count.

Modules: :mod:`~luxel.baking.recipe` (:class:`Recipe`, the defaults), :mod:`~luxel.baking.models`
(the shading models), :mod:`~luxel.baking.chunks` (the unit of work and the one chunk loop),
:mod:`~luxel.baking.memory` (:func:`bake`, :func:`bake_frame`), :mod:`~luxel.baking.store`
(:func:`bake_to_store`, resumable); ``_kernels`` holds the njit kernels.
"""

from __future__ import annotations

from .._plts import PLTs
from ..errors import BakeError
from .chunks import (NEIGHBOUR_REACH, PARALLEL_CHUNK, as_prepass, bake_chunk, chunk_textures,
                     enumerate_chunks, gather_chunk_textures, neighbours_for, recipe_chunk,
                     run_chunks)
from .memory import bake, bake_frame
from .models import AmbientOcclusion, DiffuseInterreflection, Model, Sun, model_from_dict
from .recipe import DEFAULT_PREPASS_SAMPLES, DEFAULT_SAMPLES, ESTIMATORS, Recipe
from .store import CHUNK_SIZE, adopt_sampling, bake_to_store

__all__ = ["AmbientOcclusion", "BakeError", "CHUNK_SIZE", "DEFAULT_PREPASS_SAMPLES",
           "DEFAULT_SAMPLES", "DiffuseInterreflection", "ESTIMATORS", "Model", "NEIGHBOUR_REACH",
           "PARALLEL_CHUNK", "PLTs", "Recipe", "Sun", "adopt_sampling", "as_prepass", "bake",
           "bake_chunk", "bake_frame", "bake_to_store", "chunk_textures", "enumerate_chunks",
           "gather_chunk_textures", "model_from_dict", "neighbours_for", "recipe_chunk",
           "run_chunks"]


from .._lazy import lazy_submodules as _lazy_submodules  # noqa: E402

__getattr__ = _lazy_submodules(globals())
