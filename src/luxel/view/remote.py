"""Server-side rendering for the viewer: the numba renderer draws, the browser only shows JPEGs.

For machines without a usable GPU (a cluster node reached through an SSH tunnel, a browser
with software WebGL): the page sends its view as JSON over a WebSocket, the server renders it
with :func:`luxel.render` into a reused buffer, encodes it as JPEG (or PNG, lossless, for
tests) and sends it back. Only the newest request is rendered: requests that arrive while a
frame is being made replace each other, so a fast-moving mouse never builds a queue.

A request (all keys optional but ``eye`` and ``target``)::

    {"frame": 0, "mode": "plt" | "phong" | "phong-shadows", "rep": "raw" | "vq4" | ...,
     "eye": [x, y, z], "target": [x, y, z], "up": [0, 0, 1], "fov": 30,
     "width": 1024, "height": 1024, "color_by": "type" | "none" | ATTRIBUTE,
     "cmap": "viridis", "range": [lo, hi] | null, "format": "jpeg" | "png", "quality": 85,
     "id": 17}

A reply is one binary message: a little-endian uint32 header length, the header (UTF-8
JSON: ``id``, ``width``, ``height``, ``render_ms``, ``encode_ms``, ``mode``, ``visibility``
("raster": the fused splatting kernels; "raycast" while those still compile), ``error``), then
the image bytes.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import struct
import threading
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import LuxelError
from .data import Source, ViewError

if TYPE_CHECKING:
    from ..rendering import Camera

MAX_EDGE = 4096


def _vec(req: dict, key: str, default: Any = None) -> tuple[float, float, float]:
    v = req.get(key, default)
    if v is None:
        raise ViewError(f"request needs {key!r}", 400)
    try:
        a = [float(x) for x in v]
    except (TypeError, ValueError):
        raise ViewError(f"{key!r} must be 3 numbers", 400) from None
    if len(a) != 3 or not all(math.isfinite(x) for x in a):
        raise ViewError(f"{key!r} must be 3 finite numbers", 400)
    return a[0], a[1], a[2]


def _int(req: dict, key: str, default: int, lo: int, hi: int) -> int:
    v = req.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or int(v) != v or not lo <= v <= hi:
        raise ViewError(f"{key!r} must be an integer in [{lo}, {hi}], got {v!r}", 400)
    return int(v)


def camera_from_request(req: dict) -> "Camera":
    """The :class:`luxel.Camera` of a request (ViewError 400 if malformed)."""
    from ..rendering import Camera

    eye, target = _vec(req, "eye"), _vec(req, "target")
    up = _vec(req, "up", (0.0, 0.0, 1.0))
    fov = req.get("fov", 30.0)
    if not isinstance(fov, (int, float)) or not 0.1 <= fov <= 179:
        raise ViewError(f"'fov' must be in [0.1, 179] degrees, got {fov!r}", 400)
    w = _int(req, "width", 1024, 16, MAX_EDGE)
    h = _int(req, "height", 1024, 16, MAX_EDGE)
    try:
        return Camera(eye, target, up, float(fov), w, h)
    except LuxelError as exc:
        raise ViewError(str(exc), 400) from None


def modes() -> tuple[str, ...]:
    """The shadings a request may ask for: every interactive one of the renderer's table."""
    from ..rendering import shadings

    return tuple(name for name, sh in shadings.SHADINGS.items() if sh.interactive)


class RemoteRenderer:
    """Renders viewer requests for one :class:`Source` (shared by all connections).

    One :class:`luxel.rendering.Renderer` per frame shown (the last two kept) owns that
    frame's acceleration structure, bricks, colours and textures; this class keeps only the
    output buffers of the last image size.
    """

    #: Frames whose Renderers are kept (the current one and the one being switched to).
    KEEP = 2

    def __init__(self, source: Source, prebuilt: "dict[int, Any] | None" = None) -> None:
        self.source = source
        #: frame -> a Future of (acceleration structure, bricks) built already (see
        #: :func:`luxel.view.warmup.prebuild`), handed to that frame's Renderer.
        self.prebuilt: dict[int, Any] = dict(prebuilt or {})
        self._lock = threading.Lock()
        self._making = threading.Lock()
        self._renderers: dict[int, Any] = {}
        self._checked: set[tuple[int, str]] = set()  # (frame, rep) the source offers
        self._buffers: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        #: The :class:`~luxel.view.warmup.Warmup` saying which kernels are loaded (None:
        #: render with the fused kernels, compiling them on first use).
        self.warmup = None
        #: A context manager factory entered around each render (the server's: stop the
        #: background bake and the warm-up's workers, so the frame gets every core).
        self.yielding: Any = contextlib.nullcontext
        self._views: dict[int, tuple] = {}  # frame -> (eye, target, up, fov, aspect) last seen

    def renderer(self, k: int):
        """The Renderer of frame ``k`` (made on first use; the :attr:`KEEP` latest kept)."""
        with self._making:  # one Renderer per frame, whichever thread asks first
            return self._renderer(k)

    def _renderer(self, k: int):
        from ..rendering import Renderer

        r = self._renderers.pop(k, None)
        if r is None:
            data = self.source.store if self.source.store is not None else self.source.frame(k)
            acc = bricks = None
            fut = self.prebuilt.pop(k, None)
            if fut is not None:
                with contextlib.suppress(Exception):  # failed: built again on first need
                    acc, bricks = fut.result()
            r = Renderer(data, k if self.source.store is not None else 0, accel=acc,
                         bricks=bricks)
            self._checked = {c for c in self._checked if c[0] != k}
        self._renderers[k] = r  # most recent last
        while len(self._renderers) > self.KEEP:
            self._renderers.pop(next(iter(self._renderers)))
        return r

    def _colors_spec(self, by: str):
        if by in ("", "auto"):
            return None
        if by == "none":
            from ..rendering.colors import DEFAULT_SRGB, srgb_to_linear

            return tuple(float(c) for c in srgb_to_linear(DEFAULT_SRGB))
        return by

    def render(self, req: dict) -> tuple[dict, bytes]:
        """(header, image bytes) for one request; errors become ``header["error"]``."""
        header: dict[str, Any] = {"id": req.get("id") if isinstance(req, dict) else None}
        try:
            header.update(self._render(req))
            return header, header.pop("_bytes")
        except (ViewError, LuxelError) as exc:
            header["error"] = str(exc)
            return header, b""
        except Exception as exc:  # noqa: BLE001 - a bug must not silently end the stream
            header["error"] = f"server error: {type(exc).__name__}: {exc}"
            return header, b""

    def _render(self, req: dict) -> dict:
        from ._encode import srgb8

        if not isinstance(req, dict):
            raise ViewError("request must be a JSON object", 400)
        k = req.get("frame", 0)
        if isinstance(k, bool) or not isinstance(k, int):
            raise ViewError(f"'frame' must be an integer, got {k!r}", 400)
        self.source.check_frame(k)
        mode = req.get("mode", "phong")
        allowed = modes()
        if mode not in allowed:
            raise ViewError(f"unknown mode {mode!r}; choose from {', '.join(allowed)}", 400)
        cam = camera_from_request(req)
        self._views[k] = (cam.eye, cam.target, cam.up, cam.fov_y, cam.width / cam.height)
        by = str(req.get("color_by", "auto"))
        cmap = str(req.get("cmap", "viridis"))
        rng = req.get("range")
        if rng is not None:
            try:
                rng = [float(rng[0]), float(rng[1])]
            except (TypeError, ValueError, IndexError):
                raise ViewError("'range' must be [lo, hi]", 400) from None
        fmt = req.get("format", "jpeg")
        if fmt not in ("jpeg", "png"):
            raise ViewError(f"'format' must be 'jpeg' or 'png', got {fmt!r}", 400)
        quality = _int(req, "quality", 85, 10, 100)
        with self._lock:  # one render at a time: the kernels already use every core
            r = self.renderer(k)
            spec = self._colors_spec(by)
            try:
                r.colors(spec, cmap, rng)  # resolved once per frame and spec, kept by r
            except LuxelError as exc:
                raise ViewError(str(exc), 400) from None
            kw: dict[str, Any] = {}
            from ..rendering.shadings import shading

            src = None
            if shading(mode).textures:
                rep = str(req.get("rep", "raw"))
                if (k, rep) not in self._checked:  # source.reps reads the store's metadata
                    if self.source.store is None or rep not in self.source.reps(k):
                        raise ViewError(f"frame {k} has no texture representation {rep!r}", 400)
                    self._checked.add((k, rep))
                pt = None
                if rep == "raw":
                    from .live import partial_textures

                    pt = partial_textures(self.source.store, k)
                # A bake in progress: its finished chunks, Phong + shadows for the rest
                # (PLTSource.pending, handled by the plt shading itself).
                src = pt.plt_source() if pt is not None else r.textures(rep)
                kw["plts"] = src
        # The kernels this frame needs: the fused ones once loaded, the ray-cast ones
        # (quicker to compile, the same picture) until then; waits while neither is.
        vis = "raster" if self.warmup is None else self.warmup.visibility(mode, src)
        with self._lock, self.yielding():
            t0 = time.perf_counter()
            key = (cam.height, cam.width)
            if key not in self._buffers:
                self._buffers = {key: (np.empty((cam.height, cam.width, 3), np.float32),
                                       np.empty((cam.height, cam.width, 3), np.uint8))}
            buf, rgb = self._buffers[key]
            r.render(cam, mode, colors=spec, cmap=cmap, color_range=rng, out=buf,
                     visibility=vis, **kw)
            t1 = time.perf_counter()
            srgb8(buf, rgb)
            data = encode(rgb, fmt, quality)
        t2 = time.perf_counter()
        return {"width": cam.width, "height": cam.height, "mode": mode, "format": fmt,
                "visibility": vis,
                "render_ms": round((t1 - t0) * 1e3, 2), "encode_ms": round((t2 - t1) * 1e3, 2),
                "_bytes": data}


    def note_view(self, k: int, view: str) -> None:
        """Remember the page's view of frame ``k`` (client mode, from its status polls):
        ``view`` is "ex,ey,ez,tx,ty,tz,ux,uy,uz,fov,aspect" (ignored when malformed)."""
        try:
            v = [float(x) for x in view.split(",")]
        except ValueError:
            return
        if len(v) != 11 or not all(math.isfinite(x) for x in v) or not 0.05 < v[10] < 20:
            return
        self._views[k] = (tuple(v[0:3]), tuple(v[3:6]), tuple(v[6:9]), v[9], v[10])

    def visible_chunks(self, k: int, chunk_size: int, edge: int = 160) -> list[int]:
        """Frame ``k``'s chunks of ``chunk_size`` particles, most visible in the page's last
        view first (visible pixels of an ``edge``-wide image; the fitted view before the
        page sent one), then the rest in index order."""
        from ..rendering import Camera

        with self._lock:
            r = self.renderer(k)
        n = len(r.frame)
        view = self._views.get(k)
        try:
            if view is None:
                cam = Camera.fit(r.frame, width=edge, height=max(16, edge * 3 // 4))
            else:
                eye, target, up, fov, aspect = view
                w, h = (edge, max(16, round(edge / aspect))) if aspect >= 1 else (
                    max(16, round(edge * aspect)), edge)
                cam = Camera(eye, target, up, fov, w, h)
            vis = "raster" if self.warmup is None else self.warmup.visibility("phong")
            with self._lock:  # a few milliseconds: nothing to pause for
                _, hits = r.render(cam, "phong", visibility=vis, return_hits=True)
        except LuxelError:  # e.g. the eye inside a particle: index order
            return list(range(-(-n // chunk_size)))
        ids = hits[hits >= 0]
        counts = np.bincount(ids // chunk_size, minlength=-(-n // chunk_size))
        return np.argsort(-counts, kind="stable").tolist()


def encode(rgb: np.ndarray, fmt: str = "jpeg", quality: int = 85) -> bytes:
    """(H, W, 3) uint8 -> JPEG or PNG bytes (Pillow)."""
    from PIL import Image

    bio = io.BytesIO()
    im = Image.fromarray(rgb, "RGB")
    if fmt == "png":
        im.save(bio, format="PNG", compress_level=1)
    else:
        # 4:2:0 subsampling halves the bytes; particle edges stay sharp at quality 85.
        im.save(bio, format="JPEG", quality=quality)
    return bio.getvalue()


def pack(header: dict, data: bytes) -> bytes:
    """One reply message: uint32 header length, JSON header, image bytes."""
    h = json.dumps(header).encode()
    return struct.pack("<I", len(h)) + h + data
