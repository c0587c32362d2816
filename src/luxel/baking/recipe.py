"""The bake's recipe: everything besides the scene that determines a bake's bits.

A :class:`Recipe` is a small frozen dataclass, validated once, when it is made, with the
defaults that depend on the model and estimator resolved then (``Recipe(AmbientOcclusion())
.samples == 24``, ``.counts == "neighbours"``, ``.denoise == 0.5``). ``luxel.bake``,
:func:`~luxel.baking.bake_frame` and :func:`~luxel.baking.bake_to_store` take one (or build
one from their keyword arguments), the store records :meth:`Recipe.params` as the bake's
provenance and :meth:`Recipe.from_params` reads it back, and it pickles to a few hundred
bytes: what a cluster executor sends to its workers beside the chunk ranges.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from .._rng import hash_key
from .._sphere import PARAMETRIZATIONS
from ..errors import BakeError
from .models import AmbientOcclusion, DiffuseInterreflection, Model, model_from_dict

__all__ = ["Recipe", "AO_ESTIMATORS", "COUNT_RULES", "DEFAULT_COUNTS", "DEFAULT_DENOISE",
           "DEFAULT_DI_SAMPLING", "DEFAULT_PREPASS_SAMPLES", "DEFAULT_SAMPLES",
           "DEFAULT_SPLIT_DENOISE", "ESTIMATORS", "SAMPLER_NAMES"]

#: Samples per texel when ``samples=None`` (and ``prepass_samples=None``): the smallest
#: counts whose RMSE against a high-sample reference is no worse than 49 independent
#: uniformly random samples per texel on every scene of the quality suite
#: (``luxel.scene.examples.suite()``: dense, gapped, gas, clusters, two sizes, overlapping,
#: a molecule), measured by ``bench/bench_bake.py --suite`` against an independent
#: straightforward path tracer (docs/baking.md, "The quality suite"). AO: the split estimator
#: (:data:`AO_ESTIMATORS`) at 8 for a particle with few neighbours, more for denser ones
#: (:data:`DEFAULT_COUNTS`), then the texel-space shrinkage (:data:`DEFAULT_SPLIT_DENOISE`);
#: "ao-rays": 24, the same for the "rays" estimator (session 8's default); "ao-plain": 36, the plain estimator's (every
#: particle the same count, no shrinkage: the clustered scene needs it), also DI with 0
#: bounces; the gather (3 bounces): 6 pre-pass + 20 final samples; the path tracer, whose
#: later bounces are not stratified: 40 (the gas meets it by 1%).
DEFAULT_SAMPLES = {"ao": 8, "ao-rays": 24, "ao-plain": 36, "di": 40, "di-gather": 20}
DEFAULT_PREPASS_SAMPLES = 6
#: Diffuse interreflection's default sampling (issue 17, session 9), when none of
#: ``samples``, ``prepass_samples``, ``counts`` and ``denoise`` is given: per estimator
#: (samples, pre-pass samples, counts rule, shrinkage kappa of the final pass). Under the
#: "overlaps" rule a particle that overlaps a neighbour takes ceil(3S/2) samples in each
#: pass, unshrunk (gather 6 + 20, path 41: the plain counts, which the overlapping scenes
#: need), any other S, shrunk (gather 4 + 13, path 27). A recipe that gives any of the four
#: fields is the plain estimator at :data:`DEFAULT_SAMPLES` / :data:`DEFAULT_PREPASS_SAMPLES`
#: for what it leaves out, as before this default existed.
DEFAULT_DI_SAMPLING = {"gather": (13, 4, "overlaps", 1.0), "path": (27, None, "overlaps", 1.0)}
ESTIMATORS = ("gather", "path")
#: The samplers (the kernels' codes for them are in ``chunks.SAMPLERS``).
SAMPLER_NAMES = ("sobol", "random")
#: Rules for the samples per texel of each particle (``luxel.baking.chunks.particle_counts``):
#: "uniform" (every particle ``samples``), "neighbours" (fewer for particles with many
#: spheres in their AO neighbour list: ambient occlusion only) or "overlaps" (more, and no
#: shrinkage, for particles that overlap a neighbour: diffuse interreflection only,
#: ``luxel.baking.chunks.di_particle_counts``).
COUNT_RULES = ("uniform", "neighbours", "overlaps")
#: The default rule and shrinkage for ambient occlusion with ``samples=None``.
DEFAULT_COUNTS = "neighbours"
DEFAULT_DENOISE = 0.5
#: Ambient occlusion's estimators: "rays" (each texel the mean of its own samples' rays: every
#: bake before session 9) and "split" (near caps and far rays apart, the far part pooled over
#: 3x3 texels: ``luxel.baking._ao_split``), the default.
AO_ESTIMATORS = ("rays", "split")
#: The shrinkage of the default sampling under the split estimator.
DEFAULT_SPLIT_DENOISE = 0.5

_MAX_COUNT = 1 << 20


def _count(name: str, v: Any) -> int:
    if isinstance(v, bool) or int(v) != v or not 1 <= v <= _MAX_COUNT:
        raise BakeError(f"{name} must be an integer in 1..{_MAX_COUNT}, got {v!r}")
    return int(v)


@dataclass(frozen=True)
class Recipe:
    """How to bake: model, texture size, sampling and estimator (validated when made).

    Parameters
    ----------
    model : AmbientOcclusion or DiffuseInterreflection
    resolution : texels per side (textures are resolution x resolution), 2..256
    samples : samples per texel; None: :data:`DEFAULT_SAMPLES` for the model and estimator
        (for the gather, those of the final pass; diffuse interreflection's default sampling:
        :data:`DEFAULT_DI_SAMPLING`). Resolved when the recipe is made.
    estimator : diffuse interreflection only: "gather" (default for >= 1 bounce: a
        (B-1)-bounce pre-pass, then one ray per sample and a texture lookup) or "path" (full
        paths); None for AO; with 0 bounces always "path" (both are one ray per sample)
    prepass_samples : samples per texel of the gather's pre-pass (default
        :data:`DEFAULT_PREPASS_SAMPLES`); None unless the recipe gathers
    seed : key of the random numbers, 0 <= seed < 2**63 (same scene and recipe -> same bits)
    parametrization : "latlong" (DESIGN.md) or "equal-area"
    sampler : "sobol" (randomised Sobol' set per particle, default) or "random" (independent)
    counts : ambient occlusion: the samples per texel of each particle, "uniform" (every
        particle ``samples``) or "neighbours" (``samples`` for a particle with fewer than 3
        spheres within one mean radius of its surface, 5/6 of it with 3-5, 2/3 with 6 or
        more: ``luxel.baking.chunks.particle_counts``). None: "neighbours" when
        ``samples`` is None too, else "uniform". Diffuse interreflection: "uniform" or
        "overlaps" (ceil(3S/2) samples, unshrunk, for a particle that overlaps a neighbour,
        in each pass: ``luxel.baking.chunks.di_particle_counts``); None: "overlaps" for the
        default sampling, else "uniform".
    denoise : kappa of the texel-space shrinkage applied to each texture after sampling
        (``luxel.baking._denoise``; 0: none, the plain means; for the gather, of the final
        pass; the pre-pass is never shrunk). None: for ambient occlusion
        :data:`DEFAULT_DENOISE` when ``samples`` is None too, else 0; for diffuse
        interreflection 1 under its default sampling, else 0.

    ao_estimator : ambient occlusion's estimator: "split" (near caps and far rays apart, the
        far part pooled over 3x3 texels: ``luxel.baking._ao_split``) or "rays" (each texel the
        mean of its own samples: every bake before session 9). None: "split" for the default
        sampling (samples, counts and denoise all None), else "rays"; a store's recorded
        parameters without it mean "rays" (:meth:`from_params`). Other models: None.

    With ``samples``, ``counts`` and ``denoise`` all None, ambient occlusion takes the
    default sampling: the split estimator at 8 / 10 / 16 samples by neighbours, shrinkage
    0.5 (none for a partly buried particle with 6 or more) (with ``ao_estimator="rays"``:
    session 8's 24 / 20 / 16, shrinkage 0.5); a recipe that gives
    only ``samples`` is the plain estimator (every texel the plain mean of that many
    samples), as before these fields existed. Diffuse interreflection (>= 1 bounce) with
    ``samples``, ``prepass_samples``, ``counts`` and ``denoise`` all None takes its default
    sampling (gather 4 + 13, path 27, by overlaps, shrinkage 1); giving any of them is the
    plain estimator (gather 6 + 20, path 40 for what is left out), as before session 9. A
    store's recorded parameters without ``counts`` and ``denoise`` mean "uniform" and 0
    (:meth:`from_params`).

    Raises BakeError for a value out of range or parameters that do not fit the model (an
    estimator for AO, a pre-pass without the gather, a sun too bright for the pre-pass's
    float16). Two recipes that bake the same bits compare equal (defaults are resolved).
    """

    model: Model
    resolution: int = 16
    samples: int | None = None
    estimator: str | None = None
    prepass_samples: int | None = None
    seed: int = 0
    parametrization: str = "latlong"
    sampler: str = "sobol"
    counts: str | None = None
    denoise: float | None = None
    ao_estimator: str | None = None

    def __post_init__(self) -> None:
        model = self.model
        if not isinstance(model, (AmbientOcclusion, DiffuseInterreflection)):
            raise BakeError(f"model must be AmbientOcclusion or DiffuseInterreflection, "
                            f"got {model!r}")
        res, seed = self.resolution, self.seed
        if isinstance(res, bool) or int(res) != res or not 2 <= res <= 256:
            raise BakeError(f"resolution must be an integer in 2..256, got {res!r}")
        if isinstance(seed, bool) or int(seed) != seed or not 0 <= seed < 2**63:
            raise BakeError(f"seed must be a non-negative integer below 2**63, got {seed!r}")
        if self.parametrization not in PARAMETRIZATIONS:
            raise BakeError(f"parametrization must be one of {list(PARAMETRIZATIONS)}, "
                            f"got {self.parametrization!r}")
        if self.sampler not in SAMPLER_NAMES:
            raise BakeError(f"sampler must be one of {list(SAMPLER_NAMES)}, got {self.sampler!r}")
        di_default = (isinstance(model, DiffuseInterreflection) and model.bounces > 0
                      and self.samples is None and self.prepass_samples is None
                      and self.counts is None and self.denoise is None)
        est, pre, default = self._sampling(model)
        ao_est = self._ao_estimator(model)
        counts, denoise = self._rule(model, ao_est)
        if isinstance(model, AmbientOcclusion) and counts == "uniform" and denoise == 0.0:
            default = DEFAULT_SAMPLES["ao-plain"]
        elif ao_est == "rays":
            default = DEFAULT_SAMPLES["ao-rays"]
        if di_default:
            default, dpre, counts, denoise = DEFAULT_DI_SAMPLING[est]
            pre = dpre if pre is not None else None
        samples = default if self.samples is None else _count("samples", self.samples)
        for name, v in (("resolution", int(res)), ("seed", int(seed)), ("samples", samples),
                        ("estimator", est), ("prepass_samples", pre), ("counts", counts),
                        ("denoise", denoise), ("ao_estimator", ao_est)):
            object.__setattr__(self, name, v)  # frozen: resolved once, here

    def _ao_estimator(self, model: Model) -> str | None:
        """AO's estimator after the defaults: "split" for the default sampling (samples,
        counts and denoise all None), else "rays" (what those parameters meant before
        session 9); None for diffuse interreflection."""
        est = self.ao_estimator
        if not isinstance(model, AmbientOcclusion):
            if est is not None:
                raise BakeError("ao_estimator is for ambient occlusion")
            return None
        if est is not None and est not in AO_ESTIMATORS:
            raise BakeError(f"ao_estimator must be one of {list(AO_ESTIMATORS)}, got {est!r}")
        if est is None:
            default = self.samples is None and self.counts is None and self.denoise is None
            est = "split" if default else "rays"
        return est

    def _rule(self, model: Model, ao_est: str | None = None) -> tuple[str, float]:
        """(counts, denoise) after the defaults: the default sampling of AO only when none
        of samples, counts and denoise is given."""
        counts, denoise = self.counts, self.denoise
        if counts is not None and counts not in COUNT_RULES:
            raise BakeError(f"counts must be one of {list(COUNT_RULES)}, got {counts!r}")
        if denoise is not None:
            if isinstance(denoise, bool) or not isinstance(denoise, (int, float)) or not (
                    0.0 <= float(denoise) <= 16.0):
                raise BakeError(f"denoise must be a number in 0..16, got {denoise!r}")
            denoise = float(denoise)
        if not isinstance(model, AmbientOcclusion):
            if counts == "neighbours":
                raise BakeError("counts='neighbours' is for ambient occlusion (diffuse "
                                "interreflection: 'uniform' or 'overlaps')")
            return counts or "uniform", 0.0 if denoise is None else denoise
        if counts == "overlaps":
            raise BakeError("counts='overlaps' is for diffuse interreflection (ambient "
                            "occlusion: 'uniform' or 'neighbours')")
        default = self.samples is None and counts is None and denoise is None
        if counts is None:
            counts = DEFAULT_COUNTS if default else "uniform"
        if denoise is None:
            denoise = ((DEFAULT_SPLIT_DENOISE if ao_est == "split" else DEFAULT_DENOISE)
                       if default else 0.0)
        return counts, denoise

    def _sampling(self, model: Model) -> tuple[str | None, int | None, int]:
        """(estimator, prepass_samples, default samples) after the model's rules."""
        estimator, prepass_samples = self.estimator, self.prepass_samples
        if isinstance(model, AmbientOcclusion):
            if estimator is not None:
                raise BakeError(f"estimator={estimator!r} is for diffuse interreflection; "
                                "ambient occlusion has a single estimator")
            if prepass_samples is not None:
                raise BakeError("prepass_samples is for diffuse interreflection (the gather)")
            return None, None, DEFAULT_SAMPLES["ao"]
        est = "gather" if estimator is None else estimator
        if est not in ESTIMATORS:
            raise BakeError(f"estimator must be one of {list(ESTIMATORS)}, got {estimator!r}")
        if model.bounces == 0:
            # Both estimators are then the same single ray per sample (AO with unlimited
            # distance, plus the sun): one spelling, so that either resumes the other, and
            # AO's sample count, which is what meets the bar for that estimator.
            if prepass_samples is not None:
                raise BakeError("bounces=0 has no pre-pass (a single ray per sample); leave "
                                "prepass_samples out")
            return "path", None, DEFAULT_SAMPLES["ao-plain"]
        if est == "path":
            if prepass_samples is not None:
                raise BakeError("prepass_samples is for the gather estimator")
            return est, None, DEFAULT_SAMPLES["di"]
        if model.scale() > float(np.finfo(np.float16).max):
            raise BakeError(f"T can reach {model.scale():g} with this sun and sky, beyond the "
                            "float16 range of the gather's pre-pass; use estimator='path' "
                            "or a brighter sky")
        pre = (DEFAULT_PREPASS_SAMPLES if prepass_samples is None
               else _count("prepass_samples", prepass_samples))
        return est, pre, DEFAULT_SAMPLES["di-gather"]

    @property
    def gathers(self) -> bool:
        """True when the bake is a pre-pass plus a gather pass."""
        return self.prepass_samples is not None

    def prepass(self) -> Recipe:
        """The pre-pass: the (B-1)-bounce path-traced bake, with its own random numbers."""
        if not self.gathers:
            raise BakeError("this recipe has no pre-pass (it does not gather)")
        m = self.model
        prev = DiffuseInterreflection(m.bounces - 1, m.albedo, m.sky, m.sun)  # type: ignore[union-attr]
        seed = int(hash_key(self.seed, 1, 0x50524550, 0)) & (2**63 - 1)
        # The same count rule (by overlaps, at the pre-pass's own count), never shrunk (the
        # final pass averages its lookups; shrinking the pre-pass measured no better).
        return Recipe(prev, self.resolution, self.prepass_samples, "path", None, seed,
                      self.parametrization, self.sampler, self.counts, 0.0)

    def params(self, version: bool = True) -> dict[str, Any]:
        """The bake's parameters as written into PLTs and stores (JSON-able, flat: the
        model's own fields first, "model": "ao"|"di", ..., then the sampling, and
        ``luxel_version`` unless ``version=False``: a store records the version itself, so
        that a newer luxel may resume)."""
        d = {**self.model.to_dict(), "resolution": self.resolution, "samples": self.samples,
             "seed": self.seed, "parametrization": self.parametrization,
             "sampler": self.sampler}
        if self.estimator is not None:
            d["estimator"] = self.estimator
            if self.estimator == "gather":
                d["prepass_samples"] = self.prepass_samples
        # Recorded only when they are not the plain estimator, so that a recipe that bakes
        # the bits of a store made before they existed has that store's parameters.
        if self.counts != "uniform":
            d["counts"] = self.counts
        if self.denoise != 0.0:
            d["denoise"] = self.denoise
        if self.ao_estimator == "split":
            d["ao_estimator"] = self.ao_estimator
        if version:
            from .. import __version__

            d["luxel_version"] = __version__
        return d

    @classmethod
    def from_params(cls, params: dict[str, Any]) -> Recipe:
        """The recipe of recorded parameters (:meth:`params`, e.g. a store's
        ``plt_status(k)["params"]``); a store made before the gather existed recorded no
        estimator for diffuse interreflection: it path-traced; one made before ``counts`` and
        ``denoise`` existed sampled every particle alike, without shrinkage."""
        d = dict(params)
        est = d.get("estimator")
        if d.get("model") == "di" and est is None:
            est = "path"
        return cls(model_from_dict(d), d["resolution"], d["samples"], est,
                   d.get("prepass_samples"), d.get("seed", 0),
                   d.get("parametrization", "latlong"), d.get("sampler", "sobol"),
                   d.get("counts", "uniform"), d.get("denoise", 0.0),
                   d.get("ao_estimator", "rays" if d.get("model") == "ao" else None))

    def with_sampling(self, samples: int | None, estimator: str | None,
                      prepass_samples: int | None, counts: str | None = None,
                      denoise: float | None = None, ao_estimator: str | None = None) -> Recipe:
        """This recipe with other sampling (None: the default for the model), validated."""
        return replace(self, samples=samples, estimator=estimator,
                       prepass_samples=prepass_samples, counts=counts, denoise=denoise,
                       ao_estimator=ao_estimator)


#: The recipe's fields, in order (for the keyword forms of bake, bake_frame, bake_to_store).
RECIPE_FIELDS = tuple(f.name for f in fields(Recipe))


def recipe_of(model_or_recipe: Model | Recipe, **kw: Any) -> Recipe:
    """``model_or_recipe`` as a Recipe: a Recipe as it is (the keyword arguments must then
    be at their defaults, so that nothing given is silently ignored), else
    ``Recipe(model, **kw)``."""
    if isinstance(model_or_recipe, Recipe):
        defaults = {f.name: f.default for f in fields(Recipe)}
        given = sorted(k for k, v in kw.items() if v != defaults[k])
        if given:
            raise BakeError(f"give a Recipe or its parameters, not both (also given: "
                            f"{', '.join(given)})")
        return model_or_recipe
    return Recipe(model_or_recipe, **kw)
