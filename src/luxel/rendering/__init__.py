"""CPU rendering of sphere scenes: ``render(scene, camera, shading=..., colors=...)``.

Shading models
==============

=================  ==========================================================================
``phong``          ambient + Lambert + Phong specular, one directional light (no shadows)
``phong-shadows``  the same, with a shadow ray per lit point (the paper's baseline)
``plt``            particle colour x T, T looked up bilinearly in the particle's baked
                   texture (raw, culled, VQ or PCA, decoded per pixel); no secondary rays
``reference-ao``   colour x T with T estimated per pixel by Monte Carlo with the bake's
``reference-di``   model (AmbientOcclusion / DiffuseInterreflection): the ground truth of
                   ``plt``, progressive, slow
=================  ==========================================================================

The result is a linear float32 (H, W, 3) image; :func:`write_png` encodes it as sRGB. For
``plt`` the linear value of a pixel is exactly colour x T (no exposure, no ambient term), the
outgoing radiance of a Lambertian surface of reflectance ``colour`` under the baked lighting
in units of the sky radiance.
"""

from __future__ import annotations

import math
import threading
import weakref
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .. import accel as _accel
from ..config import get_threads, max_threads
from ..config import threads as _threads
from ..errors import RenderError
from ..scene import Frame, Scene
from ._phong_kernels import (SHADE_PHONG, SHADE_PHONG_SHADOWS, band_order, box_downsample,
                       phong_kernel, splat_phong, visibility_kernel)
from .camera import Camera
from .colors import resolve_colors, srgb_to_linear
from ._plt import plt_pca_kernel, plt_raw_kernel, splat_plt_pca, splat_plt_raw
from ._raster import Bricks, build_bricks, eye_inside, raster_visibility
from ._raster import BAND as SPLAT_BAND
from ._raster import prepare as prepare_splat
from .image import to_srgb8, write_npy, write_png
from .plt import KIND_PCA, PLTSource, load_plts, plt_source, resolve_rep
from .reference import REFERENCE_SHADINGS, reference_model, reference_T
from .comparison import DiffResult, diff

__all__ = ["Camera", "Phong", "render", "SHADINGS", "write_png", "write_npy", "to_srgb8",
           "resolve_colors", "PLTSource", "plt_source", "load_plts", "resolve_rep", "reference_T",
           "accel_for", "bricks_for", "diff", "DiffResult"]

PHONG_SHADINGS = {"phong": SHADE_PHONG, "phong-shadows": SHADE_PHONG_SHADOWS}
SHADINGS = (*PHONG_SHADINGS, "plt", *REFERENCE_SHADINGS)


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


_DEFAULT_PHONG = Phong()  # frozen: shared instead of validated again per frame
_ACCEL_CACHE: "weakref.WeakKeyDictionary[Frame, _accel.AccelType]" = weakref.WeakKeyDictionary()
_BRICKS_CACHE: "weakref.WeakKeyDictionary[Frame, Bricks]" = weakref.WeakKeyDictionary()
VISIBILITY = ("raster", "raycast")


def bricks_for(frame: Frame) -> Bricks:
    """The splatting bricks of ``frame`` (see ``_raster.py``), built once and cached."""
    b = _BRICKS_CACHE.get(frame)
    if b is None:
        b = build_bricks(frame.positions, frame.radii)
        _BRICKS_CACHE[frame] = b
    return b


_COLOR_CACHE: "weakref.WeakKeyDictionary[Frame, dict]" = weakref.WeakKeyDictionary()
_SCRATCH = threading.local()


def _colors_for(f: Frame, colors: object, cmap: str, color_range: object) -> np.ndarray:
    """``resolve_colors``, remembered per frame for specs that can be keys (None, a name, 3
    numbers): building (N, 3) colours costs ~3 ms at 0.5M, a tenth of a PLT frame."""
    key = None
    try:
        if colors is None or isinstance(colors, str):
            key = (colors, cmap, None if color_range is None else tuple(map(float, color_range)))
        elif not isinstance(colors, np.ndarray) and len(colors) == 3:  # type: ignore[arg-type]
            key = (tuple(float(c) for c in colors), None, None)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        key = None
    if key is None:
        return resolve_colors(f, colors, cmap, color_range)
    per = _COLOR_CACHE.setdefault(f, {})
    cols = per.get(key)
    if cols is None:
        cols = resolve_colors(f, colors, cmap, color_range)
        cols.setflags(write=False)
        if len(per) >= 8:
            per.clear()
        per[key] = cols
    return cols


def _scratch(hs: int, ws: int) -> tuple[np.ndarray, np.ndarray]:
    """(hits, depth) buffers of this thread, reused between renders of the same size (a fresh
    12 MB pair costs ~0.5 ms of page faults per 1024x1024 frame)."""
    buf = getattr(_SCRATCH, "buf", None)
    if buf is None or buf[0].shape != (hs, ws):
        buf = (np.empty((hs, ws), np.int32), np.empty((hs, ws), np.float64))
        _SCRATCH.buf = buf
    return buf


def _offsets(ws: int) -> np.ndarray:
    """(threads, 3, band, W) float32: a band's visible-point offsets per kernel thread, for
    the fused PLT kernels (reused like :func:`_scratch`; 1.5 MB at W = 1024, 2 threads)."""
    shape = (max_threads(), 3, SPLAT_BAND, ws)
    buf = getattr(_SCRATCH, "off", None)
    if buf is None or buf.shape != shape:
        buf = np.empty(shape, np.float32)
        _SCRATCH.off = buf
    return buf


def accel_for(frame: Frame) -> _accel.AccelType:
    """The acceleration structure of ``frame``, built once and cached while the frame lives."""
    acc = _ACCEL_CACHE.get(frame)
    if acc is None:
        acc = _accel.build(frame)
        _ACCEL_CACHE[frame] = acc
    return acc


def _frame_and_plts(scene: object, frame: int, shading: str, plts: object
                    ) -> tuple[Frame, PLTSource | None]:
    """The frame to render and, for ``plt``, its textures (see :func:`render`)."""
    from ..store import Store

    src = None
    if isinstance(scene, Store):
        f = scene.scene[frame]
        if shading == "plt":
            if plts is None or isinstance(plts, str):
                src = load_plts(scene, frame, plts or "raw")
            else:
                src = plt_source(plts)
        return f, src
    f = scene[frame] if isinstance(scene, Scene) else scene
    if not isinstance(f, Frame):
        raise RenderError(f"render needs a luxel Scene, Frame or Store, got {type(scene).__name__}")
    if shading == "plt":
        if plts is None:
            raise RenderError("shading 'plt' needs textures: plts=(N, res, res) array, baked "
                              "PLTs, a compressed representation, or render a Store")
        if isinstance(plts, str):
            raise RenderError(f"plts={plts!r} names a representation; render the Store "
                              "(luxel.open(path)) to use it")
        src = plt_source(plts)
    return f, src


def render(
    scene: "Scene | Frame | object",
    camera: Camera | None = None,
    shading: str = "phong",
    colors: object = None,
    *,
    frame: int = 0,
    plts: object = None,
    cmap: str = "viridis",
    color_range: npt.ArrayLike | None = None,
    phong: Phong | None = None,
    background: npt.ArrayLike = (1.0, 1.0, 1.0),
    supersample: int = 1,
    model: object = None,
    samples: int | None = None,
    seed: int = 0,
    time_budget: float | None = None,
    progress: object = None,
    accel: _accel.AccelType | None = None,
    visibility: str = "raster",
    threads: int | None = None,
    return_hits: bool = False,
    out: np.ndarray | None = None,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Render one frame with a CPU ray caster.

    Parameters
    ----------
    scene : Scene, Frame, or a :class:`luxel.store.Store` (its scene, and its textures for
        ``plt``)
    camera : Camera, optional — default :meth:`Camera.fit` (800 x 600)
    shading : "phong", "phong-shadows", "plt", "reference-ao" or "reference-di"
    colors : see :func:`luxel.rendering.colors.resolve_colors` (None, "type", an attribute
        name, 3 linear RGB numbers, or (N, 3) linear RGB)
    frame : int — which frame of a Scene or Store
    plts : for ``plt``: (N, res, res) float array of T, :class:`luxel.baking.PLTs`, a
        compressed representation (Culled, VQ, PCA), a :class:`PLTSource`; or, rendering a
        Store, a representation name ("raw" (default), "cull", "vq4", "pca8", or "vq" /
        "pca" for the only one of that kind). Arrays are taken as lat-long; use
        :func:`plt_source` (``parametrization="equal-area"``) otherwise.
    model : for reference shadings: a :class:`luxel.AmbientOcclusion` /
        :class:`luxel.DiffuseInterreflection` (default: the model's defaults)
    samples : reference shadings: Monte Carlo samples per pixel (default 64)
    seed : reference shadings: key of the random numbers
    time_budget : reference shadings: seconds; stop after the pass that exceeds it
    progress : reference shadings: True for a progress bar, or a callable(done, total)
    cmap, color_range : colormap name and (lo, hi) when colouring by an attribute
    phong : Phong parameters (light, weights)
    background : 3 floats, linear RGB (default white)
    supersample : int s >= 1 — s x s rays per pixel on a regular sub-grid, box-filtered
    accel : a prebuilt :class:`luxel.accel.Accel` for this frame (else built and cached)
    visibility : how the visible sphere of each pixel is found: "raster" (default: sphere
        bricks splatted front to back into a depth buffer, ~3x faster than ray casting on
        dense packings) or "raycast" (a primary ray per pixel through ``accel``); both give
        the same hits and depths (tested)
    threads : threads to use (default: the current setting, all cores unless changed)
    return_hits : also return the (H, W) int32 index of the particle seen by each pixel's
        central sample
    out : optional (H, W, 3) float32 C-contiguous array to render into (and return)

    Returns
    -------
    image : (H, W, 3) float32 linear RGB; and ``hits`` (H, W) int32 (-1: background) if asked
    """
    if shading not in SHADINGS:
        raise RenderError(f"unknown shading {shading!r}; choose from {', '.join(SHADINGS)}")
    f, src = _frame_and_plts(scene, frame, shading, plts)
    if src is not None and src.n != len(f):
        raise RenderError(f"the textures ({src.name}) are for {src.n} particles, the frame "
                          f"has {len(f)}")
    ref_model = reference_model(shading, model) if shading in REFERENCE_SHADINGS else None
    if camera is None:
        camera = Camera.fit(f)
    ph = phong or _DEFAULT_PHONG
    ss = int(supersample)
    if ss < 1 or ss > 16:
        raise RenderError(f"supersample must be in 1..16, got {supersample}")
    bg = np.asarray(background, np.float64)
    if bg.shape != (3,) or not np.isfinite(bg).all():
        raise RenderError(f"background must be 3 finite numbers, got {background!r}")
    if visibility not in VISIBILITY:
        raise RenderError(f"visibility must be one of {VISIBILITY}, got {visibility!r}")
    cols = _colors_for(f, colors, cmap, color_range)
    # PLT shading after splatting traces no ray: no acceleration structure to build.
    acc = None
    if accel is not None or src is None or visibility == "raycast":
        acc = accel if accel is not None else accel_for(f)
        if len(acc.radii) != len(f):
            raise RenderError("the acceleration structure was built for another frame")
    # A camera inside a particle would see only that particle's inside.
    inside = eye_inside(bricks_for(f), *camera.eye)
    if inside >= 0:
        raise RenderError(f"the camera eye {camera.eye} is inside particle {inside}")
    if shading in PHONG_SHADINGS:
        params = np.array([ph.ambient, ph.diffuse, ph.specular, ph.shininess], np.float64)
        light = ph.world_light(camera)
    raster = camera.raster()
    hs, ws = camera.height * ss, camera.width * ss
    if out is not None:
        if out.shape != (camera.height, camera.width, 3) or out.dtype != np.float32 \
                or not out.flags.c_contiguous:
            raise RenderError(f"out must be a C-contiguous float32 array of shape "
                              f"{(camera.height, camera.width, 3)}")
        image = out
    else:
        image = np.empty((camera.height, camera.width, 3), np.float32)
    with _threads(threads if threads is not None else get_threads()) as nt:
        hits, depth = _scratch(hs, ws)
        shaded = image if ss == 1 else np.empty((hs, ws, 3), np.float32)
        if visibility == "raster" and ref_model is None:
            # Each band is splatted and shaded by one thread while its hits and depths are
            # in that core's cache (docs/render.md, "How it works").
            b = bricks_for(f)
            sp = prepare_splat(b, raster, hs, ws, nt)
            head = (b, raster, sp.rect, sp.near, sp.bstart, sp.items, sp.order, sp.band, hits,
                    depth)
            if src is None:
                splat_phong(*head, acc, cols, bg, PHONG_SHADINGS[shading], params, light,
                            shaded)
            elif src.kind == KIND_PCA:
                splat_plt_pca(*head, _offsets(ws), f.positions, cols, bg, src.planes, src.coef,
                              src.index, src.res, src.res, src.param, shaded)
            else:
                splat_plt_raw(*head, _offsets(ws), f.positions, cols, bg, src.tex, src.index,
                              src.factor, src.res, src.res, src.param, shaded)
        else:
            bands = band_order(hs, nt)
            if visibility == "raster":
                raster_visibility(bricks_for(f), raster, hits, depth, nt)
            else:
                visibility_kernel(acc, raster, bands, 4, hits, depth)
            if ref_model is not None:
                tval, _ = reference_T(acc, raster, hits, depth, bands, 4, ref_model, samples,
                                      seed, time_budget, progress)
                fg = hits >= 0
                shaded[...] = bg
                shaded[fg] = cols[hits[fg]] * tval[fg][:, None]
            elif src is None:
                phong_kernel(acc, raster, hits, depth, cols, bg, PHONG_SHADINGS[shading],
                             params, light, bands, 4, shaded)
            elif src.kind == KIND_PCA:
                plt_pca_kernel(raster, hits, depth, f.positions, cols, bg, src.planes,
                               src.coef, src.index, src.res, src.res, src.param, bands, 4,
                               shaded)
            else:
                plt_raw_kernel(raster, hits, depth, f.positions, cols, bg, src.tex,
                               src.index, src.factor, src.res, src.res, src.param, bands, 4,
                               shaded)
        if ss > 1:
            box_downsample(shaded, ss, image)
    if return_hits:
        # A copy: the buffer is reused by this thread's next render.
        return image, hits[ss // 2::ss, ss // 2::ss].copy()
    return image
