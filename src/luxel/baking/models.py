"""Shading models for the bake: frozen parameter objects, written into every output.

A texture value is irradiance normalised by the unoccluded sky, T = E / (pi * L_ref), with
L_ref the sky radiance (or, for a sun-only model, E_sun / pi). An isolated sphere under the
sky alone has T = 1 everywhere; colour x T is then the outgoing radiance of a Lambertian
surface of reflectance "colour" under this lighting, in units of L_ref.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from ..errors import BakeError


@dataclass(frozen=True)
class Sun:
    """A directional light: ``direction`` (towards the sun, normalised on construction) and
    ``irradiance`` E_sun on a surface facing it, in the units of pi x sky radiance (so
    ``irradiance = pi`` equals what the whole unoccluded sky delivers to a surface)."""

    direction: tuple[float, float, float]
    irradiance: float = math.pi

    def __post_init__(self) -> None:
        d = np.asarray(self.direction, np.float64).reshape(-1)
        if d.shape != (3,) or not np.isfinite(d).all() or np.linalg.norm(d) == 0:
            raise BakeError(f"Sun.direction must be a non-zero 3-vector, got {self.direction!r}")
        object.__setattr__(self, "direction", tuple(float(x) for x in d / np.linalg.norm(d)))
        e = float(self.irradiance)
        if not (math.isfinite(e) and e > 0):
            raise BakeError(f"Sun.irradiance must be positive, got {self.irradiance}")
        object.__setattr__(self, "irradiance", e)


@dataclass(frozen=True)
class AmbientOcclusion:
    """Cosine-weighted sky visibility: T = (1/pi) * integral of V(w) cos(theta) dw.

    ``max_distance`` (world units): occluders farther than this along a ray are ignored
    (None: unlimited, which equals ``DiffuseInterreflection(bounces=0)`` with the sky alone).
    """

    max_distance: float | None = None
    name: str = field(default="ao", init=False)

    def __post_init__(self) -> None:
        if self.max_distance is not None:
            v = float(self.max_distance)
            if not (v > 0):
                raise BakeError(f"max_distance must be positive, got {self.max_distance}")
            object.__setattr__(self, "max_distance", v)

    def scale(self) -> float:
        """Largest possible texture value (for 8-bit storage)."""
        return 1.0

    def to_dict(self) -> dict:
        return {"model": "ao", "max_distance": self.max_distance}


@dataclass(frozen=True)
class DiffuseInterreflection:
    """Light from a uniform sky (radiance ``sky``) and an optional :class:`Sun`, reaching a
    point directly or after up to ``bounces`` diffuse reflections off other particles of
    reflectance ``albedo``. How it is estimated is the bake's choice (``estimator=``: a
    gather over a (B-1)-bounce pre-pass by default, or full paths; see :mod:`luxel.baking`).
    """

    bounces: int = 3
    albedo: float = 0.8
    sky: float = 1.0
    sun: Sun | None = None
    name: str = field(default="di", init=False)

    def __post_init__(self) -> None:
        if int(self.bounces) != self.bounces or not 0 <= int(self.bounces) <= 64:
            raise BakeError(f"bounces must be an integer in 0..64, got {self.bounces}")
        object.__setattr__(self, "bounces", int(self.bounces))
        a = float(self.albedo)
        if not 0.0 <= a <= 1.0:
            raise BakeError(f"albedo must be in [0, 1], got {self.albedo}")
        object.__setattr__(self, "albedo", a)
        s = float(self.sky)
        if not (math.isfinite(s) and s >= 0):
            raise BakeError(f"sky radiance must be >= 0, got {self.sky}")
        if s == 0 and self.sun is None:
            raise BakeError("a model with sky = 0 needs a sun")
        object.__setattr__(self, "sky", s)

    @property
    def l_ref(self) -> float:
        """The radiance that normalises T: the sky's, or E_sun / pi without a sky."""
        return self.sky if self.sky > 0 else self.sun.irradiance / math.pi  # type: ignore[union-attr]

    def scale(self) -> float:
        """An upper bound of T (for 8-bit storage): full sky plus full sun."""
        e = math.pi * self.sky + (self.sun.irradiance if self.sun else 0.0)
        return e / (math.pi * self.l_ref)

    def to_dict(self) -> dict:
        d = {"model": "di", "bounces": self.bounces, "albedo": self.albedo, "sky": self.sky,
             "sun": None}
        if self.sun is not None:
            d["sun"] = asdict(self.sun)
            d["sun"]["direction"] = list(self.sun.direction)
        return d


Model = AmbientOcclusion | DiffuseInterreflection


def model_from_dict(d: dict) -> Model:
    """Inverse of ``to_dict`` (for parameters read back from a store)."""
    if d.get("model") == "ao":
        return AmbientOcclusion(d.get("max_distance"))
    if d.get("model") == "di":
        sun = d.get("sun")
        return DiffuseInterreflection(d["bounces"], d["albedo"], d.get("sky", 1.0),
                                      Sun(tuple(sun["direction"]), sun["irradiance"]) if sun else None)
    raise BakeError(f"unknown model in {d!r}")
