"""The :class:`Renderer`: one frame, rendered many times.

A Renderer owns what every image of one frame reuses: the acceleration structure, the
splatting bricks, resolved colours, prepared textures and the image buffers. Each is built
on first use by a shading that needs it (PLT shading after splatting never builds the
acceleration structure), so the first image of a frame pays for them and later ones do not.
:func:`luxel.render` is a one-call convenience over it that keeps the Renderers of the few
frames rendered last, so that calling it in a loop is as fast as holding a Renderer.
"""

from __future__ import annotations

import os
import threading
import weakref
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import accel as _accel
from ..config import get_threads, max_threads
from ..config import threads as _threads
from ..errors import RenderError
from ..scene import Frame, Scene
from ._bricks import Bricks, build_bricks, eye_inside
from ._raster import BAND as SPLAT_BAND
from ._raster import raster_visibility
from ._rays import box_downsample, visibility_kernel
from .camera import Camera
from .colors import resolve_colors
from .plt import PLTSource, load_plts, plt_source, resolve_rep
from .shadings import DEFAULT_PHONG, TWO_PASS_BAND, Pass, Phong, Shading
from .shadings import shading as _shading

__all__ = ["Renderer", "VISIBILITY"]

VISIBILITY = ("raster", "raycast")
#: Colour specs and texture objects remembered per Renderer (most recent first out).
_KEEP = 8


class Renderer:
    """Renders one frame of a Scene, a Frame or a :class:`luxel.store.Store`.

    Parameters
    ----------
    data : Scene, Frame, or Store (whose scene it renders and whose textures ``plt`` reads)
    frame : which frame of a Scene or Store
    accel : a prebuilt :class:`luxel.accel.Accel` of this frame (else built on first need)
    bricks : prebuilt splatting bricks of this frame (``_bricks.build_bricks`` of its
        positions and radii; else built on first need)

    Several threads may render with one Renderer at once (each has its own image buffers;
    the per-frame structures are built once, under a lock), and :meth:`prepare` builds what a
    shading needs from a loader thread. Arrays given as textures are converted once per array
    object: a change of the whole array in place is noticed, a few texels changed in place
    are not — pass a new array (or call :meth:`forget_textures`). Compressed representation
    objects are taken as immutable.
    """

    def __init__(self, data: "Scene | Frame | Any", frame: int = 0, *, accel=None,
                 bricks: Bricks | None = None) -> None:
        from ..store import Store

        self.store = data if isinstance(data, Store) else None
        if self.store is not None:
            k = self.store._check_frame(frame)
            f = self.store.scene[k]
        elif isinstance(data, Scene):
            k = int(frame)
            f = data[k]
        else:
            k = int(frame)
            f = data
        if not isinstance(f, Frame):
            raise RenderError(f"render needs a luxel Scene, Frame or Store, got {type(data).__name__}")
        self.frame: Frame = f
        self.index = k
        self._accel = accel
        if accel is not None:
            self._check_accel(accel)
        if bricks is not None and len(bricks.ids) != len(f):
            raise RenderError("the bricks were built for another frame")
        self._bricks: Bricks | None = bricks
        self._colors: dict[Any, np.ndarray] = {}
        self._textures: dict[Any, tuple[Any, PLTSource]] = {}
        self._local = threading.local()  # per-thread image buffers
        # One lock each: the acceleration structure and the bricks may be built at once by
        # two threads (their kernels release the GIL: the viewer's first frame needs both).
        self._build_accel = threading.Lock()
        self._build_bricks = threading.Lock()

    def __repr__(self) -> str:
        src = f"store {self.store.path}" if self.store is not None else "a frame"
        return f"<Renderer of frame {self.index} of {src}, {len(self.frame)} particles>"

    # ------------------------------------------------------------------ per-frame state
    @property
    def accel(self) -> _accel.AccelType:
        """The frame's acceleration structure, built on first use."""
        if self._accel is None:
            with self._build_accel:
                if self._accel is None:
                    self._accel = _accel.build(self.frame)
        return self._accel

    @property
    def bricks(self) -> Bricks:
        """The frame's splatting bricks (see ``_bricks.py``), built on first use."""
        if self._bricks is None:
            with self._build_bricks:
                if self._bricks is None:
                    self._bricks = build_bricks(self.frame.positions, self.frame.radii)
        return self._bricks

    def _check_accel(self, acc) -> None:
        if len(acc.radii) != len(self.frame):
            raise RenderError("the acceleration structure was built for another frame")

    def colors(self, colors: object = None, cmap: str = "viridis",
               color_range: npt.ArrayLike | None = None) -> np.ndarray:
        """(N, 3) float32 linear colours (see :func:`luxel.rendering.colors.resolve_colors`),
        remembered for specs that can be keys (None, a name, 3 numbers): building them costs
        ~3 ms at 0.5M particles, a tenth of a PLT frame."""
        key = None
        try:
            if colors is None or isinstance(colors, str):
                key = (colors, cmap, None if color_range is None
                       else tuple(map(float, color_range)))  # type: ignore[arg-type]
            elif not isinstance(colors, np.ndarray) and len(colors) == 3:  # type: ignore[arg-type]
                key = (tuple(float(c) for c in colors), None, None)  # type: ignore[union-attr]
        except (TypeError, ValueError):
            key = None
        if key is None:
            return resolve_colors(self.frame, colors, cmap, color_range)
        cols = self._colors.get(key)
        if cols is None:
            cols = resolve_colors(self.frame, colors, cmap, color_range)
            cols.setflags(write=False)
            if len(self._colors) >= _KEEP:
                self._colors.clear()
            self._colors[key] = cols
        return cols

    def textures(self, plts: object = None) -> PLTSource:
        """The textures ``plts`` as the PLT kernels read them, prepared once.

        ``plts``: None or a representation name ("raw", "cull", "vq4", "pca8", "vq", "pca")
        of the store rendered; or (N, res, res) float T, :class:`luxel.baking.PLTs`, a
        compressed representation, a :class:`PLTSource` (see :func:`plt_source`). A store's
        representation is read again when it changed on disk (a re-bake, a recompression).
        """
        if plts is None or isinstance(plts, str):
            if self.store is None:
                if plts is None:
                    raise RenderError("shading 'plt' needs textures: plts=(N, res, res) array, "
                                      "baked PLTs, a compressed representation, or render a "
                                      "Store")
                raise RenderError(f"plts={plts!r} names a representation; render the Store "
                                  "(luxel.open(path)) to use it")
            rep = plts or "raw"
            if rep != "raw" and not (self.store.frame_dir(self.index) / "reps" / rep).is_dir():
                rep = resolve_rep(self.store, self.index, rep)  # "vq" -> "vq4"; or an error
            key: Any = ("rep", rep)
            stamp: Any = _disk_stamp(self.store, self.index, rep)
            hit = self._textures.get(key)
            if hit is not None and stamp is not None and hit[0] == stamp:
                return hit[1]
            src = load_plts(self.store, self.index, rep)
        elif isinstance(plts, PLTSource):
            src = plts
            key = stamp = None
        else:
            frame = _plts_frame(plts, self.index)
            key = ("obj", id(plts))
            stamp = _fingerprint(plts, frame)
            hit = self._textures.get(key)
            if hit is not None and hit[0][0]() is plts and hit[0][1] == stamp:
                return hit[1]
            src = plt_source(plts, frame=frame)
            try:
                stamp = (weakref.ref(plts), stamp)
                # A dead object's entry would keep its textures (often the user's own array,
                # which a PLTSource shares) alive: drop it with the object.
                weakref.finalize(plts, self._textures.pop, key, None)
            except TypeError:  # not weak-referenceable: convert every time
                key = None
        if src.n != len(self.frame):
            raise RenderError(f"the textures ({src.name}) are for {src.n} particles, the frame "
                              f"has {len(self.frame)}")
        if key is not None and stamp is not None:
            if len(self._textures) >= _KEEP:
                self._textures.clear()
            self._textures[key] = (stamp, src)
        return src

    def forget_textures(self) -> None:
        """Drop the prepared textures (after changing an array given as ``plts`` in place)."""
        self._textures.clear()

    def _buffers(self, hs: int, ws: int) -> tuple[np.ndarray, np.ndarray]:
        """This thread's (hits, depth) buffers, reused between images of the same size (a
        fresh 12 MB pair costs ~0.5 ms of page faults per 1024x1024 frame)."""
        buf = getattr(self._local, "buf", None)
        if buf is None or buf[0].shape != (hs, ws):
            buf = self._local.buf = (np.empty((hs, ws), np.int32), np.empty((hs, ws), np.float64))
        return buf

    def offsets(self, ws: int) -> np.ndarray:
        """This thread's (threads, 3, band, W) float32 band buffer of visible-point offsets,
        for the fused PLT kernels (1.5 MB at W = 1024, 2 threads)."""
        shape = (max_threads(), 3, SPLAT_BAND, ws)
        off = getattr(self._local, "off", None)
        if off is None or off.shape != shape:
            off = self._local.off = np.empty(shape, np.float32)
        return off

    def prepare(self, shading: str = "phong", *, plts: object = None, colors: object = None,
                cmap: str = "viridis", color_range: npt.ArrayLike | None = None,
                visibility: str = "raster") -> "Renderer":
        """Build now what rendering ``shading`` will need (for a loader thread that prepares
        the next frame while this thread renders); returns self."""
        s = _shading(shading)
        if s.textures:
            self.textures(plts)
        if s.accel or visibility == "raycast":
            self.accel
        self.bricks  # noqa: B018 - the camera check and splatting use them
        self.colors(colors, cmap, color_range)
        return self

    # ------------------------------------------------------------------ rendering
    def render(
        self,
        camera: Camera | None = None,
        shading: str = "phong",
        colors: object = None,
        *,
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
        """Render the frame; the parameters and result are those of :func:`luxel.render`."""
        s = _shading(shading)
        f = self.frame
        src = self.textures(plts) if s.textures else None
        ref_model = _model_for(s, model) if s.model is not None else None
        if camera is None:
            camera = Camera.fit(f)
        ss = int(supersample)
        if ss < 1 or ss > 16:
            raise RenderError(f"supersample must be in 1..16, got {supersample}")
        bg = np.asarray(background, np.float64)
        if bg.shape != (3,) or not np.isfinite(bg).all():
            raise RenderError(f"background must be 3 finite numbers, got {background!r}")
        if visibility not in VISIBILITY:
            raise RenderError(f"visibility must be one of {VISIBILITY}, got {visibility!r}")
        cols = self.colors(colors, cmap, color_range)
        if accel is not None:
            self._check_accel(accel)
        # A camera inside a particle would see only that particle's inside.
        inside = eye_inside(self.bricks, *camera.eye)
        if inside >= 0:
            raise RenderError(f"the camera eye {camera.eye} is inside particle {inside}")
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
            hits, depth = self._buffers(hs, ws)
            shaded = image if ss == 1 else np.empty((hs, ws, 3), np.float32)
            p = Pass(renderer=self, camera=camera, raster=camera.raster(), colors=cols,
                     background=bg, hits=hits, depth=depth, image=shaded, threads=nt,
                     textures=src, model=ref_model, samples=samples, seed=seed,
                     time_budget=time_budget, progress=progress, phong=phong or DEFAULT_PHONG,
                     accel_override=accel)
            if visibility == "raster" and s.fused is not None:
                s.fused(p)
            else:
                if visibility == "raster":
                    raster_visibility(self.bricks, p.raster, hits, depth, nt)
                else:
                    visibility_kernel(p.accel, p.raster, p.bands, TWO_PASS_BAND, hits, depth)
                s.shade(p)
            if ss > 1:
                box_downsample(shaded, ss, image)
            if return_hits:
                # A copy: the buffer is reused by this thread's next image.
                return image, hits[ss // 2::ss, ss // 2::ss].copy()
        return image


def _model_for(s: Shading, model: object):
    """The bake model of a reference-like shading: ``model`` if given (its type must fit),
    else the default of the shading's first model class."""
    classes = s.model or ()
    if model is None:
        return classes[0]()
    if not isinstance(model, classes):
        raise RenderError(f"shading {s.name!r} needs a {' or '.join(c.__name__ for c in classes)} "
                          f"model, got {type(model).__name__}")
    return model


def _disk_stamp(store, k: int, rep: str) -> tuple | None:
    """What identifies the stored version of representation ``rep`` of frame ``k``: the
    inode, mtime and size of its ``zarr.json`` and of the bake's (rewritten by every finish,
    re-bake and recompression; the bake's says how a representation is parametrized). A
    stat is ~5 us where re-reading the textures costs ~100 ms at 0.5M. None when it cannot
    be told (then the textures are read)."""
    d = store.frame_dir(k)
    paths = [d / "plts" / "zarr.json"] + ([] if rep == "raw" else [d / "reps" / rep / "zarr.json"])
    try:
        sts = [os.stat(p) for p in paths]
    except OSError:
        return None
    return (rep, *((st.st_ino, st.st_mtime_ns, st.st_size) for st in sts))


def _plts_frame(plts: object, index: int) -> int:
    """The frame of a :class:`~luxel.baking.PLTs` to render for frame ``index``: ``index``
    if it was baked, else the only frame of a one-frame bake (textures baked from the frame
    itself, ``luxel.bake(frame, ...)``, are frame 0 of their PLTs)."""
    from ..baking import PLTs

    if isinstance(plts, PLTs) and index not in plts.frames and len(plts.frames) == 1:
        return plts.frames[0]
    return index


def _fingerprint(obj: object, frame: int = 0) -> tuple:
    """A cheap identity check of a texture object given as ``plts``: shape, dtype, buffer
    address and 64 values spread over it (an array changed in place as a whole, e.g.
    ``tex *= 2``, is noticed; a single texel changed in place is not — see Renderer).
    Compressed representations are taken as immutable (their type is the check)."""
    from ..baking import PLTs

    a = obj
    if isinstance(obj, PLTs):
        a = obj.frame(frame) if frame in obj.frames else None
    if not isinstance(a, np.ndarray):
        return (type(obj).__name__,)
    step = max(1, a.size // 64)
    return (a.shape, a.dtype.str, a.__array_interface__["data"][0],
            np.asarray(a.flat[::step][:64]).tobytes())
