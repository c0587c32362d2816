"""CPU rendering of sphere scenes: :class:`Renderer` (one frame, many images) and
:func:`render` (one call).

The shading models are the table :data:`SHADINGS` (:mod:`luxel.rendering.shadings`):
``phong``, ``phong-shadows`` (the paper's baseline), ``plt`` (baked textures: raw, culled,
VQ or PCA, decoded per pixel), ``reference-ao`` / ``reference-di`` (per-pixel Monte Carlo,
the ground truth of ``plt``); :func:`luxel.rendering.shadings.register` adds one.

The result is a linear float32 (H, W, 3) image; :func:`write_png` encodes it as sRGB. For
``plt`` the linear value of a pixel is exactly colour x T (no exposure, no ambient term), the
outgoing radiance of a Lambertian surface of reflectance ``colour`` under the baked lighting
in units of the sky radiance.
"""

from __future__ import annotations

import os
import threading
import weakref
from collections import OrderedDict
from pathlib import Path

import numpy as np
import numpy.typing as npt

from .. import accel as _accel
from ..scene import Frame, Scene
from .camera import Camera
from .colors import resolve_colors, srgb_to_linear
from .comparison import DiffResult, diff
from .image import to_srgb8, write_npy, write_png
from .plt import PLTSource, load_plts, plt_source, resolve_rep
from .reference import reference_T
from .renderer import VISIBILITY, Renderer
from .shadings import SHADINGS, Pass, Phong, Shading, register

__all__ = ["Camera", "DiffResult", "PLTSource", "Pass", "Phong", "Renderer", "SHADINGS",
           "Shading", "VISIBILITY", "diff", "forget", "load_plts", "plt_source", "reference_T",
           "register", "render", "renderer_for", "resolve_colors", "resolve_rep",
           "srgb_to_linear", "to_srgb8", "write_npy", "write_png"]

#: Renderers of the frames :func:`render` drew last (most recent last); a few, so that a
#: loop over views of one frame, or two frames alternating, builds nothing twice, while a
#: long series keeps no more than this many frames' bricks and textures alive
#: (:func:`forget` drops them). Held here, not in the frames, because the convenience has no
#: object of its own to keep them in; code that holds a Renderer needs none of this.
RECENT = 4
_RECENT: "OrderedDict[tuple, tuple[weakref.ref | None, Renderer]]" = OrderedDict()
_RECENT_LOCK = threading.Lock()


def renderer_for(data: "Scene | Frame | object", frame: int = 0) -> Renderer:
    """The :class:`Renderer` :func:`render` uses for ``frame`` of ``data`` (a Scene, Frame or
    Store): one of the :data:`RECENT` kept, or a new one.

    A store is known by its path, its creation time and the identity of its root
    ``zarr.json`` (a store made again at the same path is another store), not by the Store
    object, so that ``luxel.render(luxel.open(path), ...)`` in a loop reuses one Renderer
    too; a Scene's or Frame's frame by the frame object itself.
    """
    from ..store import Store

    if isinstance(data, Store):
        k = data._check_frame(frame)
        try:
            st = os.stat(Path(data.path) / "zarr.json")
        except OSError:
            return Renderer(data, k)
        key: tuple = ("store", str(Path(data.path).resolve()), data.attrs.get("created"),
                      st.st_ino, st.st_mtime_ns, k)
        check = None
    else:
        owner = data[frame] if isinstance(data, Scene) else data
        try:
            check = weakref.ref(owner)
        except TypeError:
            return Renderer(data, frame)
        key = ("frame", id(owner), int(frame) if isinstance(data, Scene) else 0)
    with _RECENT_LOCK:
        hit = _RECENT.get(key)
        if hit is not None and (hit[0] is None or hit[0]() is hit[1].frame):
            _RECENT.move_to_end(key)
            return hit[1]
    r = Renderer(data, frame)
    with _RECENT_LOCK:
        _RECENT[key] = (check, r)
        while len(_RECENT) > RECENT:
            _RECENT.popitem(last=False)
    return r


def forget() -> None:
    """Drop the Renderers :func:`render` keeps (their frames' structures, textures and
    buffers), e.g. to free memory after rendering a large scene."""
    with _RECENT_LOCK:
        _RECENT.clear()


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
    """Render one frame with the CPU renderer.

    A convenience over :class:`Renderer`: the Renderers of the last few frames drawn are
    kept (:func:`renderer_for`), so that calling this in a loop builds the acceleration
    structure, bricks, colours and textures of a frame once, as holding a Renderer does.

    Parameters
    ----------
    scene : Scene, Frame, or a :class:`luxel.store.Store` (its scene, and its textures for
        ``plt``)
    camera : Camera, optional — default :meth:`Camera.fit` (800 x 600)
    shading : a name in :data:`SHADINGS`: "phong", "phong-shadows", "plt", "reference-ao",
        "reference-di", or one registered
    colors : see :func:`luxel.rendering.colors.resolve_colors` (None, "type", an attribute
        name, 3 linear RGB numbers, or (N, 3) linear RGB)
    frame : int — which frame of a Scene or Store
    plts : for ``plt``: (N, res, res) float array of T, :class:`luxel.baking.PLTs`, a
        compressed representation (Culled, VQ, PCA), a :class:`PLTSource`; or, rendering a
        Store, a representation name ("raw" (default), "cull", "vq4", "pca8", or "vq" /
        "pca" for the only one of that kind). Arrays are taken as lat-long; use
        :func:`plt_source` (``parametrization="equal-area"``) otherwise. An array is
        converted once per array object (see :class:`Renderer` about changing it in place).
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
    accel : a prebuilt :class:`luxel.accel.Accel` for this frame (else built and kept)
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
    from .shadings import shading as _shading

    _shading(shading)  # an unknown name is refused before anything is built
    return renderer_for(scene, frame).render(
        camera, shading, colors, plts=plts, cmap=cmap, color_range=color_range, phong=phong,
        background=background, supersample=supersample, model=model, samples=samples,
        seed=seed, time_budget=time_budget, progress=progress, accel=accel,
        visibility=visibility, threads=threads, return_hits=return_hits, out=out)


from .._lazy import lazy_submodules as _lazy_submodules  # noqa: E402

__getattr__ = _lazy_submodules(globals())
