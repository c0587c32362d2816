"""The one table of shading models: name -> kernels and what each needs.

:data:`SHADINGS` is read by :class:`luxel.rendering.Renderer` (and so by
:func:`luxel.render`), by ``luxel render --shading`` (its choices and which options apply)
and by the viewer's server-side mode (every shading that is not Monte Carlo per pixel).
Adding a shading is one :func:`register` call; nothing else needs editing.

=================  ==========================================================================
``phong``          ambient + Lambert + Phong specular, one directional light (no shadows)
``phong-shadows``  the same, with a shadow ray per lit point (the paper's baseline)
``plt``            particle colour x T, T looked up bilinearly in the particle's baked
                   texture (raw, culled, VQ or PCA, decoded per pixel); no secondary rays.
                   Particles a bake in progress has not reached (``PLTSource.pending``)
                   get ``phong-shadows`` instead, so a partial bake shows as a whole picture
``reference-ao``   colour x T with T estimated per pixel by Monte Carlo with the bake's
``reference-di``   model (AmbientOcclusion / DiffuseInterreflection): the ground truth of
                   ``plt``, progressive, slow
=================  ==========================================================================

A shading is a :class:`Shading`: a ``shade(p)`` function that turns a visibility pass
(``p.hits``, ``p.depth``) into colours in ``p.image``, optionally a ``fused(p)`` function
that splats and shades band by band in one kernel (used with splatted visibility, the
default), and flags saying what it needs, so that only that is built: the acceleration
structure, baked textures, a bake model, the Phong light. ``p`` is a :class:`Pass`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import RenderError
from ._phong_kernels import SHADE_PHONG, SHADE_PHONG_SHADOWS, phong_kernel, splat_phong
from ._plt import plt_pca_kernel, plt_raw_kernel, splat_plt_pca, splat_plt_raw
from .camera import Camera
from .plt import KIND_PCA

if TYPE_CHECKING:
    from ..scene import Frame
    from .plt import PLTSource
    from .renderer import Renderer

__all__ = ["Pass", "Phong", "SHADINGS", "Shading", "register", "shading"]


@dataclass(frozen=True)
class Phong:
    """Parameters of the Phong shading models.

    ==============  =======  ==============================================================
    parameter       default  meaning
    ==============  =======  ==============================================================
    ambient         0.25     constant ambient term (fraction of the particle colour)
    diffuse         0.75     Lambert term weight
    specular        0.25     white specular highlight weight
    shininess       40       Phong exponent
    light           see ->   direction *towards* the light, (3,) floats
    light_space     camera   "camera": light given as (right, up, towards-viewer) in the
                             camera frame, so the lighting follows the view; "world": world axes
    ==============  =======  ==============================================================

    The default light (-0.1, 0.5, 0.85) in camera space comes from above and slightly left
    of the viewer: for the usual three-quarter view of a block all three visible faces are
    lit (n.l = 0.85, 0.47, 0.23 for the fitted default view), so the shape reads at once,
    and shadows fall downward into cracks and pores, where the paper's comparison happens.
    """

    ambient: float = 0.25
    diffuse: float = 0.75
    specular: float = 0.25
    shininess: float = 40.0
    light: tuple[float, float, float] = (-0.1, 0.5, 0.85)
    light_space: str = "camera"

    def __post_init__(self) -> None:
        for name in ("ambient", "diffuse", "specular", "shininess"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0):
                raise RenderError(f"Phong.{name} must be finite and >= 0, got {v}")
        if self.light_space not in ("camera", "world"):
            raise RenderError(f"Phong.light_space must be 'camera' or 'world', got {self.light_space!r}")
        l = np.asarray(self.light, np.float64)
        if l.shape != (3,) or not np.isfinite(l).all() or np.linalg.norm(l) == 0:
            raise RenderError(f"Phong.light must be a non-zero 3-vector, got {self.light!r}")

    def world_light(self, camera: Camera) -> np.ndarray:
        """(3,) float64 unit world-space direction towards the light for this camera."""
        l = np.asarray(self.light, np.float64)
        if self.light_space == "camera":
            fwd, right, up = camera.basis()
            l = right * l[0] + up * l[1] - fwd * l[2]
        return l / np.linalg.norm(l)

    def weights(self) -> np.ndarray:
        """(4,) float64 (ambient, diffuse, specular, shininess) as the kernels take them."""
        return np.array([self.ambient, self.diffuse, self.specular, self.shininess], np.float64)


DEFAULT_PHONG = Phong()  # frozen: shared instead of validated again per frame


@dataclass(eq=False)
class Pass:
    """One image being made: what a shading's functions read, and where they write.

    Arrays are those of the (supersampled) raster, Hs = height x s, Ws = width x s.

    ==============  ===========================================================================
    field           meaning
    ==============  ===========================================================================
    renderer        the :class:`~luxel.rendering.Renderer` of the frame (its ``accel``,
                    ``bricks`` and buffers; built on first use)
    camera          the :class:`Camera`; ``raster`` its (12,) float64 packing for the kernels
    colors          (N, 3) float32 linear particle colours
    background      (3,) float64 linear background colour
    hits, depth     (Hs, Ws) int32 particle index (-1: background) and float64 distance along
                    the unit primary ray; filled before ``shade``, by ``fused`` itself
    image           (Hs, Ws, 3) float32 output, linear RGB
    threads         threads the kernels run on
    textures        ``plt``-like shadings: the :class:`~luxel.rendering.PLTSource`
    model           reference-like shadings: the bake model; ``samples``, ``seed``,
                    ``time_budget``, ``progress`` their Monte Carlo settings
    phong           the :class:`Phong` parameters (lit shadings)
    ==============  ===========================================================================
    """

    renderer: "Renderer"
    camera: Camera
    raster: np.ndarray
    colors: np.ndarray
    background: np.ndarray
    hits: np.ndarray
    depth: np.ndarray
    image: np.ndarray
    threads: int
    textures: "PLTSource | None" = None
    model: Any = None
    samples: int | None = None
    seed: int = 0
    time_budget: float | None = None
    progress: Any = None
    phong: Phong = DEFAULT_PHONG
    accel_override: Any = None
    _bands: np.ndarray | None = field(default=None, repr=False)

    @property
    def frame(self) -> "Frame":
        """The frame rendered."""
        return self.renderer.frame

    @property
    def accel(self):
        """The frame's acceleration structure (``accel=`` of the call, else the renderer's)."""
        return self.accel_override if self.accel_override is not None else self.renderer.accel

    @property
    def bands(self) -> np.ndarray:
        """Band order of the two-pass kernels (bands of :data:`TWO_PASS_BAND` rows, interleaved
        over the threads)."""
        if self._bands is None:
            from ._rays import band_order

            self._bands = band_order(self.hits.shape[0], self.threads, TWO_PASS_BAND)
        return self._bands

    def splat(self) -> tuple:
        """The leading arguments of the fused band kernels: the bricks and their projection
        for this raster, then ``hits`` and ``depth``."""
        from ._raster import prepare

        b = self.renderer.bricks
        hs, ws = self.hits.shape
        sp = prepare(b, self.raster, hs, ws, self.threads)
        return (b, self.raster, sp.rect, sp.near, sp.bstart, sp.items, sp.order, sp.band,
                self.hits, self.depth)

    def offsets(self) -> np.ndarray:
        """The fused PLT kernels' per-thread band buffer of visible-point offsets."""
        return self.renderer.offsets(self.hits.shape[1])


#: Rows per band of the two-pass kernels.
TWO_PASS_BAND = 4


@dataclass(frozen=True)
class Shading:
    """A shading model of the renderer.

    ===========  =================================================================================
    field        meaning
    ===========  =================================================================================
    name         what ``shading=`` / ``--shading`` call it
    summary      one line for ``--help`` and messages
    shade        ``shade(p: Pass)``: fill ``p.image`` from ``p.hits`` / ``p.depth`` (two passes)
    fused        optional ``fused(p: Pass)``: splat and shade band by band (splatted visibility)
    accel        needs the acceleration structure (secondary rays, or its centres and radii)
    textures     reads baked textures (``plts=``; a store's representations)
    model        reference-like: the bake model class(es) it takes (``model=``), default the first
    lit          takes the :class:`Phong` parameters and light
    interactive  fast enough for the viewer's server-side mode (not Monte Carlo per pixel)
    ===========  =================================================================================
    """

    name: str
    summary: str
    shade: Callable[[Pass], None]
    fused: Callable[[Pass], None] | None = None
    accel: bool = False
    textures: bool = False
    model: tuple[type, ...] | None = None
    lit: bool = False
    interactive: bool = True

    @property
    def sampled(self) -> bool:
        """Monte Carlo per pixel: takes ``samples``, ``seed``, ``time_budget``, ``progress``."""
        return self.model is not None


#: name -> Shading, in the order ``--help`` lists them.
SHADINGS: dict[str, Shading] = {}


def register(s: Shading, *, replace: bool = False) -> Shading:
    """Add ``s`` to :data:`SHADINGS` (RenderError if the name is taken, unless ``replace``)."""
    if not isinstance(s, Shading):
        raise RenderError(f"register takes a Shading, got {type(s).__name__}")
    if s.name in SHADINGS and not replace:
        raise RenderError(f"a shading named {s.name!r} exists already")
    SHADINGS[s.name] = s
    return s


def shading(name: str) -> Shading:
    """The :class:`Shading` called ``name`` (RenderError naming the choices otherwise)."""
    s = SHADINGS.get(name) if isinstance(name, str) else None
    if s is None:
        raise RenderError(f"unknown shading {name!r}; choose from {', '.join(SHADINGS)}")
    return s


# --------------------------------------------------------------------------- built-ins

def _phong_shading(code: int) -> tuple[Callable[[Pass], None], Callable[[Pass], None]]:
    def shade(p: Pass) -> None:
        phong_kernel(p.accel, p.raster, p.hits, p.depth, p.colors, p.background, code,
                     p.phong.weights(), p.phong.world_light(p.camera), p.bands,
                     TWO_PASS_BAND, p.image)

    def fused(p: Pass) -> None:
        # Each band is splatted and shaded by one thread while its hits and depths are in
        # that core's cache (docs/rendering.md, "How it works").
        splat_phong(*p.splat(), p.accel, p.colors, p.background, code, p.phong.weights(),
                    p.phong.world_light(p.camera), p.image)

    return shade, fused


def _pending_phong(p: Pass) -> None:
    """Phong + shadows over the pixels whose particle is ``pending`` (not baked yet)."""
    pend = p.textures.pending
    if pend is None:
        return
    fg = p.hits >= 0
    sel = np.zeros(p.hits.shape, bool)
    sel[fg] = pend[p.hits[fg]]
    if not sel.any():
        return
    # The two-pass kernel over the whole raster, then a masked copy: one extra shading pass
    # while a bake runs, instead of a third kernel family that mixes the two per pixel.
    tmp = np.empty_like(p.image)
    phong_kernel(p.accel, p.raster, p.hits, p.depth, p.colors, p.background,
                 SHADE_PHONG_SHADOWS, p.phong.weights(), p.phong.world_light(p.camera),
                 p.bands, TWO_PASS_BAND, tmp)
    p.image[sel] = tmp[sel]


def _plt_shade(p: Pass) -> None:
    _plt_shade_only(p)
    _pending_phong(p)


def _plt_shade_only(p: Pass) -> None:
    s, pos = p.textures, p.frame.positions
    if s.kind == KIND_PCA:
        plt_pca_kernel(p.raster, p.hits, p.depth, pos, p.colors, p.background, s.planes,
                       s.coef, s.index, s.res, s.res, s.param, p.bands, TWO_PASS_BAND, p.image)
    else:
        plt_raw_kernel(p.raster, p.hits, p.depth, pos, p.colors, p.background, s.tex, s.index,
                       s.factor, s.res, s.res, s.param, p.bands, TWO_PASS_BAND, p.image)


def _plt_fused(p: Pass) -> None:
    s, pos = p.textures, p.frame.positions
    if s.kind == KIND_PCA:
        splat_plt_pca(*p.splat(), p.offsets(), pos, p.colors, p.background, s.planes, s.coef,
                      s.index, s.res, s.res, s.param, p.image)
    else:
        splat_plt_raw(*p.splat(), p.offsets(), pos, p.colors, p.background, s.tex, s.index,
                      s.factor, s.res, s.res, s.param, p.image)
    _pending_phong(p)  # the fused kernels fill hits and depth too


def _reference_shade(p: Pass) -> None:
    from .reference import reference_T

    tval, _ = reference_T(p.accel, p.raster, p.hits, p.depth, p.bands, TWO_PASS_BAND, p.model,
                          p.samples, p.seed, p.time_budget, p.progress)
    fg = p.hits >= 0
    p.image[...] = p.background
    p.image[fg] = p.colors[p.hits[fg]] * tval[fg][:, None]


def _builtins() -> None:
    from ..baking.models import AmbientOcclusion, DiffuseInterreflection

    shade, fused = _phong_shading(SHADE_PHONG)
    register(Shading("phong", "ambient + Lambert + specular, one light, no shadows", shade,
                     fused, accel=True, lit=True))
    shade, fused = _phong_shading(SHADE_PHONG_SHADOWS)
    register(Shading("phong-shadows", "Phong with a shadow ray per lit point (the paper's "
                     "baseline)", shade, fused, accel=True, lit=True))
    # PLT shading after splatting traces no ray: no acceleration structure to build.
    register(Shading("plt", "colour x T looked up in the baked textures (raw, cull, VQ, PCA)",
                     _plt_shade, _plt_fused, textures=True))
    register(Shading("reference-ao", "colour x T by Monte Carlo per pixel, ambient occlusion "
                     "(slow)", _reference_shade, accel=True, model=(AmbientOcclusion,),
                     interactive=False))
    register(Shading("reference-di", "colour x T by Monte Carlo per pixel, diffuse "
                     "interreflection (slow)", _reference_shade, accel=True,
                     model=(DiffuseInterreflection,), interactive=False))


_builtins()
