"""Warm-up: the kernels the page can ask the server for, compiled (or loaded) before they are
needed, the ones of the first frame first, and the compiling done in other processes.

numba compiles a kernel on its first call: about a minute for the server-side renderer's
kernels on a fresh 2-core machine, well under a second each from the on-disk cache (see
:mod:`luxel.config`). Compiling in the server itself would keep the first frame waiting for
every kernel (numba compiles one kernel at a time per process, and holds the GIL while it
types them), so:

* **Steps.** Each step renders a tiny image through :class:`~luxel.rendering.Renderer` (the
  same path as the page's requests) to compile one group of kernels:

  ===============  ==================================================================
  ``accel``        the acceleration structure and splatting bricks of frame 0 (in the
                   server only: real work on the real frame)
  ``encode``       the sRGB conversion of the frames streamed to the page
  ``ray-phong``    ray-cast visibility and the two-pass Phong (+ shadows) shader; also
                   what lights the particles a bake in progress has not reached
  ``ray-plt-V``    the two-pass PLT shader for textures of variant V (``u8``: 8-bit codes,
                   ``f32``: float textures or codebooks, ``pca``)
  ``splat-phong``  splatted visibility fused with Phong (the fast path, ~1.4x)
  ``splat-plt-V``  splatted visibility fused with the PLT lookup
  ===============  ==================================================================

  The ``ray-*`` kernels compile in a quarter of the time of the fused ``splat-*`` ones, so
  the server draws with ray-cast visibility (the same picture) until the fused kernels are
  in, per request (:meth:`Warmup.visibility`).

* **Workers.** The steps run first in two child processes (``python -m luxel.view.warmup``)
  on a synthetic frame of 27 spheres whose arrays have the types of the real ones, so that
  they fill numba's on-disk cache on both cores while the server answers the page. As a
  worker reports a step done, the server runs the same step on the real frame, which then
  loads the kernels from the cache (a fraction of a second). A marker per step in the cache
  folder records that it was compiled: a warm start runs every step in the server at once
  and starts no worker. A lock per step keeps two viewers started together from compiling
  the same kernels twice. Without an on-disk cache (``LUXEL_NUMBA_CACHE=0``) or for
  in-process use (``workers=False``) the steps compile in the server, in the same order.

The server answers ``GET /api/status`` with :meth:`Warmup.state` (the page shows what it
waits for) and draws a request as soon as the steps its mode needs are loaded.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

#: Edge of the warm-up images (pixels): big enough to hit particles, cheap to render.
EDGE = 48
#: Texture variants: how a PLTSource's arrays are typed (see :func:`variant`).
VARIANTS = ("u8", "f32", "pca")
_PREFIX = "luxel-warmup"

NAMES = {"accel": "acceleration structure of frame 0", "encode": "image encoder",
         "grid": "acceleration structure kernels", "bricks": "splatting brick kernels",
         "ray-vis": "ray-cast visibility kernel", "ray-shade": "two-pass Phong shader",
         "ray-phong": "Phong + shadows kernels (ray-cast)",
         "splat-phong": "Phong + shadows kernels (splatting)"}
for _v, _w in (("u8", "8-bit textures"), ("f32", "float textures"), ("pca", "PCA")):
    NAMES[f"ray-plt-{_v}"] = f"PLT kernels, {_w} (ray-cast)"
    NAMES[f"splat-plt-{_v}"] = f"PLT kernels, {_w} (splatting)"


def variant(src) -> str:
    """The texture variant of a :class:`~luxel.rendering.PLTSource`: "u8", "f32" or "pca"."""
    from ..rendering.plt import KIND_PCA

    if src.kind == KIND_PCA:
        return "pca"
    return "u8" if src.tex.dtype == np.uint8 else "f32"


def keys_for(mode: str, src=None) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(steps for splatted visibility, steps for ray-cast visibility) that a frame of
    ``mode`` with textures ``src`` (a PLTSource, for "plt") needs."""
    if mode != "plt":
        return ("accel", "encode", "splat-phong"), ("accel", "encode", "ray-phong")
    v = variant(src)
    extra = ("ray-phong",) if src.pending is not None else ()  # Phong + shadows for pending
    return (("accel", "encode", f"splat-plt-{v}", *extra),
            ("accel", "encode", f"ray-plt-{v}", *extra))


def _marker_dir() -> Path | None:
    """Where the step markers live: beside the numba cache they describe (None: no cache)."""
    import numba

    from .. import config  # noqa: F401 - sets numba.config.CACHE_DIR

    if os.environ.get("LUXEL_NUMBA_CACHE", "1") == "0":
        return None
    d = getattr(numba.config, "CACHE_DIR", "") or ""
    return Path(d) / "view-warmup" if d else None


# --------------------------------------------------------------------------- the steps
class Steps:
    """The warm-up steps over one Renderer (the real frame 0, or the workers' synthetic one).

    ``run(key)`` renders what compiles the kernels of step ``key`` (see the module docstring).
    """

    def __init__(self, renderer) -> None:
        self.r = renderer
        f = renderer.frame
        lo, hi = f.bounds()
        c = 0.5 * (np.asarray(lo, np.float64) + np.asarray(hi, np.float64))
        # Half the box's diagonal: every sphere lies within it (no pass over the particles).
        rad = max(0.5 * float(np.linalg.norm(np.asarray(hi) - np.asarray(lo))), 1e-6)
        from ..rendering import Camera

        eye = c + rad * 3.0 * np.array([-0.55, 0.7, 0.45])
        self.camera = Camera(tuple(eye), tuple(c), (0.0, 0.0, 1.0), 30.0, EDGE, EDGE)
        self._img = np.empty((EDGE, EDGE, 3), np.float32)

    def run(self, key: str) -> None:
        """Run step ``key``."""
        if key == "grid":  # a worker: the grid's build kernels
            from .. import accel as _accel

            _accel.build(self.r.frame, kind="grid")
        elif key == "bricks":  # a worker: the bricks' build kernels and the inside check
            from ..rendering._bricks import build_bricks, eye_inside

            f = self.r.frame
            eye_inside(build_bricks(f.positions, f.radii), *self.camera.eye)
        elif key == "accel":
            # The bricks in a second thread while this one builds the acceleration
            # structure (both kernels release the GIL): ~2x on the first frame's path.
            failed: list[BaseException] = []

            def bricks() -> None:
                try:
                    self.r.bricks  # noqa: B018 - built (and kept by the Renderer)
                except BaseException as exc:  # noqa: BLE001 - raised in this thread below
                    failed.append(exc)

            t = threading.Thread(target=bricks, name="luxel-warmup-bricks", daemon=True)
            t.start()
            self.r.accel  # noqa: B018
            t.join()
            if failed:
                raise failed[0]
            # The renderer's inside-a-particle check, with the bricks' kernels.
            from ..rendering._bricks import eye_inside

            eye_inside(self.r.bricks, *self.camera.eye)
        elif key == "encode":
            encode_step()
        elif key in ("ray-phong", "splat-phong", "ray-vis", "ray-shade"):
            self._render("phong-shadows", "raster" if key == "splat-phong" else "raycast")
        elif key.startswith(("ray-plt-", "splat-plt-")):
            how, v = key.rsplit("-", 1)[0], key.rsplit("-", 1)[1]
            self._plt(v, how == "ray-plt")
        else:
            raise ValueError(f"unknown warm-up step {key!r}")

    def _render(self, mode: str, visibility: str, **kw: Any) -> None:
        self.r.render(self.camera, mode, visibility=visibility,
                      out=self._img, **kw)

    def fake_textures(self, v: str, pending: bool):
        """A PLTSource of variant ``v`` for this frame: one texture (particle 0), the rest
        black, or pending (not baked yet) when ``pending``."""
        from ..rendering.plt import KIND_PCA, KIND_TABLE, PLTSource

        n, res = len(self.r.frame), 16
        index = np.full(n, -1, np.int32)
        index[:1] = 0
        pend = None
        if pending:
            pend = np.ones(n, bool)
            pend[:1] = False
        if v == "pca":
            planes = np.full((res * res, 3), 0.25, np.float32)
            return PLTSource(KIND_PCA, n, res, 0, "warm-up", index, planes=planes,
                             coef=np.full((1, 2), 0.5, np.float32), pending=pend)
        tex = np.full((1, res * res), 128, np.uint8 if v == "u8" else np.float32)
        return PLTSource(KIND_TABLE, n, res, 0, "warm-up", index, tex=tex,
                         factor=1.0 / 255.0 if v == "u8" else 1.0, pending=pend)

    def _plt(self, v: str, raycast: bool) -> None:
        if not raycast:
            # Fused: the kernel is the same with or without pending particles (their Phong
            # pass is the ray-phong step's kernel).
            self._render("plt", "raster", plts=self.fake_textures(v, False))
            return
        # Two-pass: only the PLT shader is this step's; the ray-cast visibility pass is
        # ray-phong's, so it is skipped here (in a worker, see _skip_visibility).
        self._render("plt", "raycast", plts=self.fake_textures(v, False))


def encode_step() -> None:
    """The ``encode`` step: sRGB conversion and JPEG encoding of a small image."""
    from ._encode import srgb8
    from .remote import encode

    encode(srgb8(np.zeros((EDGE, EDGE, 3), np.float32)), "jpeg")


def synthetic_frame():
    """27 spheres on a 3 x 3 x 3 lattice: a Frame whose arrays have the real frames' types."""
    from ..scene import Frame

    g = np.arange(3, dtype=np.float32) * 2.5
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    return Frame(pos, np.ones(len(pos), np.float32))


def synthetic_accel(frame, kind: str = "grid"):
    """An acceleration structure of ``frame`` built in NumPy, with the field types of
    :func:`luxel.accel.build`'s: one grid cell (or one BVH leaf) holding every sphere. A
    worker's render steps use it, so that they compile none of the build kernels (the
    ``grid`` step's; BVH: the server's)."""
    from ..accel import BVHAccel, GridAccel

    c, r = frame.positions, frame.radii
    n = len(r)
    lo = (c.astype(np.float64) - r[:, None]).min(axis=0) - 1e-3
    hi = (c.astype(np.float64) + r[:, None]).max(axis=0) + 1e-3
    items = np.arange(n, dtype=np.int32)
    if kind == "bvh":
        return BVHAccel(c, r, lo[None].astype(np.float32), hi[None].astype(np.float32),
                        np.zeros(1, np.int32), np.full(1, n, np.int32), items)
    spheres = np.ascontiguousarray(np.concatenate([c, r[:, None]], axis=1), np.float32)
    return GridAccel(c, r, lo, np.full(3, float(np.max(hi - lo))), np.ones(3, np.int64),
                     np.array([0, n], np.int64), items, spheres)


def synthetic_bricks(frame):
    """The splatting bricks of ``frame`` built in NumPy (field types of
    ``build_bricks``'): one brick holding every sphere, sorted by octant."""
    from ..rendering._bricks import Bricks

    c, r = frame.positions, frame.radii
    lo = c.min(axis=0).astype(np.float64)
    h = max(float(np.max(c.max(axis=0) - lo)), 1e-6) * (1 + 1e-6)
    octant = ((c - lo) / h >= 0.5).astype(np.int64) @ np.array([1, 2, 4])
    order = np.argsort(octant, kind="stable")
    sub = np.zeros(9, np.int64)
    np.cumsum(np.bincount(octant, minlength=8), out=sub[1:])
    spheres = np.ascontiguousarray(np.concatenate([c, r[:, None]], axis=1)[order], np.float32)
    c64, r64 = c.astype(np.float64), r.astype(np.float64)[:, None]
    return Bricks(lo, np.full(3, h), np.ones(3, np.int64), np.array([0, len(r)], np.int64),
                  sub, spheres, order.astype(np.int32), (c64 - r64).min(axis=0)[None],
                  (c64 + r64).max(axis=0)[None], np.array([float(r.max())]))


#: What a worker's step skips (its kernels are another step's): the ray-cast visibility
#: pass (an empty image instead) or the two-pass Phong shader (nothing drawn).
_SKIP = {"ray-vis": ("shadings", "phong_kernel"), "ray-shade": ("renderer", "visibility_kernel")}


@contextlib.contextmanager
def _skipping(key: str) -> Iterator[None]:
    """In a worker: the kernel another step compiles replaced by a stand-in for step
    ``key``, so that the two halves of ray-phong compile on two cores at once, and a
    ray-plt step compiles only its shader."""
    import importlib

    what = _SKIP.get(key) or (("renderer", "visibility_kernel") if key.startswith("ray-plt-")
                              else None)
    # Every render step: the renderer's eye-inside-a-particle check is the bricks step's.
    swaps = [("renderer", "eye_inside")] + ([what] if what is not None else [])

    def empty_visibility(acc, raster, bands, band, hits, depth):
        hits.fill(-1)
        depth.fill(np.inf)

    def no_shading(*args):
        pass

    def outside(*args):
        return -1

    stand_in = {"visibility_kernel": empty_visibility, "eye_inside": outside}
    saved = []
    for m, name in swaps:
        mod = importlib.import_module(f"luxel.rendering.{m}")
        if hasattr(mod, name):
            saved.append((mod, name, getattr(mod, name)))
            setattr(mod, name, stand_in.get(name, no_shading))
    try:
        yield
    finally:
        for mod, name, old in saved:
            setattr(mod, name, old)


def _locked(key: str):
    """An exclusive lock on step ``key`` across processes (a held file; None if no cache)."""
    d = _marker_dir()
    if d is None:
        return None
    try:
        import fcntl

        d.mkdir(parents=True, exist_ok=True)
        fh = open(d / f"{key}.lock", "a")  # noqa: SIM115 - held until the step is done
        fcntl.flock(fh, fcntl.LOCK_EX)
        return fh
    except (ImportError, OSError):
        return None


def _mark(key: str) -> None:
    d = _marker_dir()
    if d is not None:
        with contextlib.suppress(OSError):
            d.mkdir(parents=True, exist_ok=True)
            (d / key).touch()


def marked(key: str) -> bool:
    """Whether step ``key``'s kernels are in the on-disk cache (a worker or a server ran it)."""
    d = _marker_dir()
    return d is not None and (d / key).exists()


#: The worker steps of the first frame (Phong + shadows, ray-cast): the others (fused and
#: PLT kernels) wait until the server has loaded these, so that they do not take the cores
#: from the first frame's compiling.
FIRST = frozenset({"accel", "grid", "bricks", "encode", "ray-vis", "ray-shade"})
#: Niceness a worker takes before the fused (``splat-*``) steps: they only make frames
#: ~1.4x faster, so a background bake's kernels and chunks (luxel.view.preview) come first.
LATE_NICE = 15


def worker_main(argv: list[str] | None = None) -> int:
    """``python -m luxel.view.warmup --steps K1,K2 [--accel grid|bvh|-]``: compile steps on
    the synthetic frame, printing ``luxel-warmup done KEY`` (or ``failed KEY: why``) after
    each. ``--accel -``: the server answers on stdin, a line with the acceleration
    structure's kind (read when a step first needs it: the server decides it on the real
    frame meanwhile), then a line when the first frame's kernels are in; the steps not in
    :data:`FIRST` wait for that second line (or the end of stdin)."""
    ap = argparse.ArgumentParser(prog="python -m luxel.view.warmup")
    ap.add_argument("--steps", required=True)
    ap.add_argument("--accel", default="grid")
    a = ap.parse_args(argv)
    from ..rendering import Renderer

    frame = synthetic_frame()
    kind = a.accel
    held = a.accel == "-"
    steps: Steps | None = None
    for key in a.steps.split(","):
        # Wait for the server's answers before taking the step's lock: a worker waiting
        # for a server that never answers (stopped, or an in-process server left running)
        # must hold no lock, or every later warm-up of the step waits on it too (seen: a
        # test run hung on ray-vis.lock). EOF (the server gone) -> grid, go on.
        if kind == "-" and key not in ("accel", "grid", "bricks", "encode") and not marked(key):
            kind = sys.stdin.readline().strip() or "grid"
        if held and key not in FIRST and not marked(key):
            sys.stdin.readline()
            held = False
        if key.startswith("splat-") and not marked(key) and os.name == "posix":
            with contextlib.suppress(OSError):
                os.nice(max(0, LATE_NICE - os.nice(0)))
        fh = _locked(key)
        try:
            if not marked(key):
                if key in ("accel", "grid", "bricks"):  # the build kernels (any kind starts so)
                    own = Steps(Renderer(frame, accel=synthetic_accel(frame),
                                         bricks=synthetic_bricks(frame)))
                    for k in ("grid", "bricks") if key == "accel" else (key,):
                        own.run(k)
                elif key == "encode":
                    encode_step()
                else:
                    if steps is None:
                        # Built in NumPy: this worker compiles no other step's kernels.
                        steps = Steps(Renderer(frame, accel=synthetic_accel(frame, kind),
                                               bricks=synthetic_bricks(frame)))
                    with _skipping(key):
                        steps.run(key)
                _mark(key)
            print(f"{_PREFIX} done {key}", flush=True)
        except Exception as exc:  # noqa: BLE001 - reported; the server compiles it itself
            print(f"{_PREFIX} failed {key}: {type(exc).__name__}: {exc}", flush=True)
        finally:
            if fh is not None:
                fh.close()
    return 0


def split(todo: list[str]) -> tuple[list[str], list[str]]:
    """The steps ``todo`` as two workers' lists, the first frame's kernels (ray-cast
    Phong + shadows) halved between them so that both finish together: the grid and the
    ray-cast visibility on the first, the encoder, the bricks and the two-pass shader on the
    second; then (after the first frame, see :data:`FIRST`) the fused Phong on the first,
    the PLT shaders and their fused kernels on the second."""
    halves, acc = "ray-phong" in todo, "accel" in todo
    a = [k for k, want in (("grid", acc), ("ray-vis", halves),
                           ("splat-phong", "splat-phong" in todo)) if want and not marked(k)]
    b = [k for k, want in (("encode", "encode" in todo), ("bricks", acc), ("ray-shade", halves))
         if want and not marked(k)]
    return a, b + [k for k in todo if "-plt-" in k and not marked(k)]


def spawn(steps: list[str]) -> subprocess.Popen:
    """Start a worker on ``steps`` (it reads the acceleration structure's kind from stdin)."""
    cmd = [sys.executable, "-m", "luxel.view.warmup", "--steps", ",".join(steps),
           "--accel", "-"]

    def child() -> None:  # die with the server
        # Not niced: the workers are the first frame's critical path (a nice of 5 made a
        # cold start on a loaded machine slower than compiling in the server); the server
        # stops them while it renders a frame instead.
        with contextlib.suppress(Exception):
            import ctypes

            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)

    return subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True,
                            preexec_fn=child if os.name == "posix" else None)


def prestart(texture_variants: tuple[str, ...] = ()) -> list[tuple[subprocess.Popen, list[str]]]:
    """Start the workers of a cold start at once (``luxel view`` calls it before it reads
    the file and makes the store, seconds the compiling need not wait): Phong, and the PLT
    kernels of ``texture_variants`` (e.g. ``("u8",)`` for the bake it will start). Hand
    the result to :class:`Warmup` (``started=``), which plans the rest around them."""
    if _marker_dir() is None:
        return []
    todo = ["accel", "encode", "ray-phong", "splat-phong"]
    todo += [f"{h}-plt-{v}" for v in texture_variants for h in ("ray", "splat")]
    todo = [k for k in todo if not marked(k)]
    if not set(todo) & {"accel", "encode", "ray-phong"}:
        # The first frame's kernels are cached: no worker would shorten this start, and two
        # starting would take the cores from it (the warm-up starts them after the frame).
        return []
    return [(spawn(steps), steps) for steps in split(todo) if steps]


def prebuild(frame):
    """Start building ``frame``'s acceleration structure and splatting bricks in threads
    (their kernels release the GIL) when their kernels are cached: a warm start's first
    frame then does not wait for them (``luxel view`` calls it as soon as the file is read,
    so they are built while the store is made and the server starts). Returns a Future of
    (accel, bricks) for :class:`~luxel.view.remote.RemoteRenderer` (``prebuilt=``), or None
    on a cold start (then the kernels compile in a worker, not here)."""
    if not marked("accel"):
        return None
    from concurrent.futures import Future

    fut: Future = Future()

    def build() -> None:
        from .. import accel as _accel
        from ..rendering._bricks import build_bricks

        out: dict[str, Any] = {}

        def bricks() -> None:
            with contextlib.suppress(Exception):  # missing: the Renderer builds them
                out["bricks"] = build_bricks(frame.positions, frame.radii)

        try:
            t = threading.Thread(target=bricks, name="luxel-prebuild-bricks", daemon=True)
            t.start()
            acc = _accel.build(frame)
            t.join()
            fut.set_result((acc, out.get("bricks")))
        except BaseException as exc:  # noqa: BLE001 - the Renderer builds it again
            fut.set_exception(exc)

    threading.Thread(target=build, name="luxel-prebuild", daemon=True).start()
    return fut


# --------------------------------------------------------------------------- the server side
class Warmup:
    """The warm-up of a :class:`RemoteRenderer` (``start()``).

    ``first`` (an Event) is set once frames of every mode can be drawn (ray-cast kernels
    at least), ``ready`` once every step is done (or failed). ``state()`` is JSON:
    ``ready``, ``first``, ``step`` (what is compiled or loaded now), ``done``, ``total``,
    ``seconds`` (since the start), ``steps`` (key -> seconds from the start until it was
    usable here), ``compiled`` (worker step -> seconds until a worker reported it),
    ``failed`` (key -> why), ``error`` (the first failure), ``workers`` (running).

    Parameters
    ----------
    remote : the RemoteRenderer whose frame 0 is warmed up
    partial : the page may ask for a bake in progress (pending particles)
    workers : compile in child processes (True) or in this process (False)
    started : workers already running (:func:`prestart`): (process, steps) pairs
    """

    def __init__(self, remote, partial: bool = True, workers: bool = True,
                 started: "list[tuple[subprocess.Popen, list[str]]] | tuple" = ()) -> None:
        self.remote = remote
        remote.warmup = self
        self.partial = partial
        self.workers = workers and _marker_dir() is not None
        self.first = threading.Event()
        #: set once Phong + shadows can be drawn (the first frame's kernels; ``first`` also
        #: waits for the PLT shaders): the background bake starts then (ViewServer)
        self.phong = threading.Event()
        self.ready = threading.Event()
        self._cond = threading.Condition()
        self._t0 = time.perf_counter()
        self._step = "starting"
        self._done: dict[str, float] = {}
        self._compiled: dict[str, float] = {}  # worker step -> when it reported
        self._failed: dict[str, str] = {}
        self._error: str | None = None
        self._procs: list[subprocess.Popen] = [p for p, _ in started]
        self._started = [k for _, steps in started for k in steps]
        self._paused = 0
        self._stopped = False
        self._steps: Steps | None = None
        self._keys: list[str] = []
        self._groups: list[str] = []
        self._planned = False
        self._more: set[str] = set()  # groups added after the plan, being warmed up
        self._kind: str | None = None  # frame 0's acceleration structure, once built
        self._released = False  # the workers were told to go on past the first frame

    # -- plan ---------------------------------------------------------------------------
    def _variants(self) -> list[str]:
        """The texture variants the page can ask for: the bake's (partial or done) and
        those of frame 0's stored representations."""
        src = self.remote.source
        if src.store is None:
            return []
        out: list[str] = []
        st = src.store.plt_status(0) if src.store.n_frames else None
        if st is not None or self.partial:
            dtype = (st or {}).get("dtype", "uint8")
            out.append("u8" if dtype == "uint8" else "f32")
        r = self.remote.renderer(0)
        for rep in src.reps(0):
            if rep == "raw":
                continue
            try:
                out.append(variant(r.textures(rep)))  # read once here; kept by the Renderer
            except Exception:  # noqa: BLE001 - a damaged representation: the page says so
                continue
        return list(dict.fromkeys(out))

    # -- control ------------------------------------------------------------------------
    def start(self) -> "Warmup":
        """Start in a daemon thread (the workers are started from it)."""
        self._t0 = time.perf_counter()
        threading.Thread(target=self.run, name="luxel-warmup", daemon=True).start()
        return self

    def stop(self) -> None:
        """Stop the workers (what they compiled stays in the cache)."""
        self._stopped = True
        for p in self._procs:
            if p.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    p.send_signal(signal.SIGCONT)
                    p.kill()

    @contextlib.contextmanager
    def paused(self) -> Iterator[None]:
        """While inside, the workers are stopped (SIGSTOP), so a frame renders on every core."""
        with self._cond:
            self._paused += 1
            if self._paused == 1:
                self._signal(signal.SIGSTOP)
        try:
            yield
        finally:
            with self._cond:
                self._paused -= 1
                if self._paused == 0:
                    self._signal(signal.SIGCONT)

    def _signal(self, sig: int) -> None:
        for p in self._procs:
            if p.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    p.send_signal(sig)

    # -- the run ------------------------------------------------------------------------
    def run(self) -> None:
        """Run every step (in this thread, starting workers as planned); sets ``first`` and
        ``ready`` even when steps fail."""
        try:
            self._run()
        except Exception as exc:  # noqa: BLE001 - the page shows why; frames still try
            self._error = f"{self._step}: {type(exc).__name__}: {exc}"
        finally:
            self._release()  # a worker must never wait on a warm-up that is over
            self._step = "ready" if self._error is None else "failed"
            with self._cond:
                self.phong.set()
                self.first.set()
                self.ready.set()
                self._cond.notify_all()

    def _run(self) -> None:
        r = self.remote.renderer(0)
        self._steps = Steps(r)
        groups = ["phong"] + [f"plt-{v}" for v in self._variants()]
        # Per group a ray-cast step (quick to compile) and a fused one; a group whose fused
        # kernels are cached needs no ray-cast step, except Phong where a bake in progress
        # lights its pending particles with the two-pass Phong kernel.
        plan = ["accel", "encode"]
        for g in groups:
            if not marked(f"splat-{g}") or (g == "phong" and self.partial):
                plan.append(f"ray-{g}")
        plan += [f"splat-{g}" for g in groups]
        with self._cond:
            self._keys, self._groups, self._planned = plan, groups, True
            self._cond.notify_all()
        # The workers' steps: ray-phong in two halves (visibility, shader), one per worker,
        # so that both cores compile the first frame's kernels; then the fused Phong on one,
        # the PLT shaders and their fused kernels on the other.
        pending: set[str] = set(self._started)  # the prestarted workers' steps
        todo = [k for k in plan if not marked(k) and k not in pending
                and not (k == "ray-phong" and {"ray-vis", "ray-shade"} <= pending)
                and not (k == "accel" and {"grid", "bricks"} <= pending)]
        def spawn_todo() -> None:
            for steps in split(todo):
                steps = [k for k in steps if k not in pending]
                if steps:
                    self._spawn(steps)
                    pending.update(steps)

        # Nothing of the first frame to compile (its kernels cached, the fused ones not):
        # the workers start once it can be drawn, not beside it.
        later = (self.workers and bool(todo) and not self._procs
                 and not set(todo) & {"accel", "encode", "ray-phong"})
        if self.workers and todo and not later:
            spawn_todo()
        reports = self._reports(self._procs) if pending else iter(())

        def wait_for(keys: set[str]) -> None:
            while keys & pending:
                key = next(reports, None)
                if key is None:  # the workers are gone: the rest here
                    pending.clear()
                else:
                    pending.discard(key)

        # The real frame's accel and bricks: their kernels from the workers' first steps
        # (under the same locks: never compiled twice), the work here.
        wait_for({"grid", "bricks"})
        fhs = [_locked("grid"), _locked("bricks")]
        try:
            self._do("accel")
        finally:
            for fh in fhs:
                if fh is not None:
                    fh.close()
        self._kind = "bvh" if type(r.accel).__name__ == "BVHAccel" else "grid"
        for p in self._procs:
            self._tell(p, self._kind)
        # Then, in plan order, each step once the workers reported what it needs (at once
        # when they do not do it). A ray-cast PLT step also runs the real ray-cast
        # visibility: after ray-phong. Once the first frame's kernels are in, the workers
        # go on with the rest (see FIRST).
        need = {"ray-phong": {"ray-vis", "ray-shade"}}
        waiting = [k for k in plan if k != "accel"]
        while waiting and not self._stopped:
            if not ({"encode", "ray-phong"} & set(waiting)):
                self._release()
                if later:
                    later = False
                    spawn_todo()
                    reports = self._reports(self._procs) if pending else iter(())
            runnable = [k for k in waiting if not (need.get(k, {k}) & pending)
                        and not (k.startswith("ray-plt") and "ray-phong" in waiting)]
            if runnable:
                waiting.remove(runnable[0])
                self._do(runnable[0])
                continue
            self._step = f"{NAMES.get(waiting[0], waiting[0])}, compiling"
            key = next(reports, None)  # the next report, whichever it is
            if key is None:  # the workers are gone: the rest here
                pending.clear()
            else:
                pending.discard(key)

    def _extend(self, group: str) -> None:
        """Warm up a texture group the plan did not have (a representation written after
        the start, e.g. by ``luxel compress``): a worker for its steps, loaded as reported.
        Called with ``_cond`` held."""
        keys = [f"ray-{group}", f"splat-{group}"]
        self._groups.append(group)
        self._keys += keys
        self._more.add(group)

        def more() -> None:
            try:
                todo = [k for k in keys if not marked(k)]
                if self.workers and todo:
                    for key in self._reports([self._spawn(todo)]):
                        if key in keys and key not in self._done:
                            self._do(key)
                for key in keys:  # cached ones, or what a dead worker left
                    if key not in self._done and not self._stopped:
                        self._do(key)
            finally:
                with self._cond:
                    self._more.discard(group)
                    self._cond.notify_all()

        threading.Thread(target=more, name=f"luxel-warmup-{group}", daemon=True).start()

    def _reports(self, procs: list[subprocess.Popen]) -> Iterator[str]:
        """Keys as the workers report them (done or failed: either way the server runs the
        step itself next, loading or compiling); ends when every worker has exited."""
        import queue

        q: queue.Queue = queue.Queue()

        def read(p: subprocess.Popen) -> None:
            for line in p.stdout:  # type: ignore[union-attr]
                parts = line.split(None, 2)
                if len(parts) >= 3 and parts[0] == _PREFIX:
                    q.put(parts[2].split(":")[0].strip())
            p.wait()
            q.put(None)

        for p in procs:
            threading.Thread(target=read, args=(p,), daemon=True).start()
        alive = len(procs)
        while alive:
            key = q.get()
            if key is None:
                alive -= 1
            else:
                self._compiled[key] = round(time.perf_counter() - self._t0, 2)
                yield key

    def _spawn(self, steps: list[str]) -> subprocess.Popen:
        p = spawn(steps)
        self._procs.append(p)
        if self._kind is not None:  # a later worker (_extend): told everything at once
            self._tell(p, self._kind)
            self._tell(p, "go", close=True)
        return p

    @staticmethod
    def _tell(p: subprocess.Popen, line: str, close: bool = False) -> None:
        """A line to worker ``p``'s stdin (see :func:`worker_main`); ``close``: the last."""
        with contextlib.suppress(OSError, AttributeError, ValueError):
            p.stdin.write(line + "\n")  # type: ignore[union-attr]
            p.stdin.flush()  # type: ignore[union-attr]
            if close:
                p.stdin.close()  # type: ignore[union-attr]

    def _release(self) -> None:
        """The first frame's kernels are in (or will not be): the workers go on."""
        if self._released:
            return
        self._released = True
        for p in self._procs:
            self._tell(p, "go", close=True)

    def _do(self, key: str) -> None:
        self._step = NAMES.get(key, key)
        try:
            assert self._steps is not None
            self._steps.run(key)
        except Exception as exc:  # noqa: BLE001 - that path is not offered; others are
            self._failed[key] = f"{type(exc).__name__}: {exc}"
            if self._error is None:
                self._error = f"{self._step}: {self._failed[key]}"
        if key not in self._failed:
            _mark(key)  # its kernels are in the cache now (loaded or compiled here)
        with self._cond:
            self._done[key] = round(time.perf_counter() - self._t0, 2)
            d = self._done
            if "accel" in d and "encode" in d and ("ray-phong" in d or "splat-phong" in d):
                self.phong.set()
            if self._first_ok():
                self.first.set()
            self._cond.notify_all()

    def _first_ok(self) -> bool:
        # Each mode of the page can be drawn (ray-cast at least), pending particles too.
        d = self._done
        if "accel" not in d or "encode" not in d:
            return False
        if self.partial and "ray-phong" in self._keys and "ray-phong" not in d:
            return False
        return all(f"ray-{g}" in d or f"splat-{g}" in d for g in self._groups)

    # -- what requests use --------------------------------------------------------------
    def visibility(self, mode: str, src=None, timeout: float | None = None) -> str:
        """"raster" or "raycast": how to render a frame of ``mode`` (textures ``src``) now;
        waits until one of the two is loaded (up to ``timeout`` seconds, then "raster").
        Textures of a variant the plan lacked are warmed up now (:meth:`_extend`)."""
        fused, ray = keys_for(mode, src)
        group = fused[2][len("splat-"):]
        both = set(fused) | set(ray)
        ok = lambda keys: all(k in self._done and k not in self._failed for k in keys)  # noqa: E731
        end = None if timeout is None else time.monotonic() + timeout
        with self._cond:
            while True:
                if self._planned and group not in self._groups and not self._stopped:
                    self._extend(group)
                if ok(fused):
                    return "raster"
                if ok(ray):
                    return "raycast"
                # Everything planned for it tried (a step failed), or the warm-up is over:
                # the renderer compiles what it needs.
                if self._planned and all(k in self._done for k in both if k in self._keys):
                    return "raster"
                if self.ready.is_set() and group not in self._more:
                    return "raster"
                left = None if end is None else end - time.monotonic()
                if left is not None and left <= 0:
                    return "raster"
                self._cond.wait(left)

    def state(self) -> dict[str, Any]:
        """Progress as JSON (see the class)."""
        total = max(len(self._keys), 1)
        return {"ready": self.ready.is_set(), "first": self.first.is_set(), "step": self._step,
                "done": len(self._done), "total": total,
                "seconds": round(time.perf_counter() - self._t0, 2),
                "steps": dict(self._done), "compiled": dict(self._compiled),
                "failed": dict(self._failed), "error": self._error,
                "workers": sum(p.poll() is None for p in self._procs)}


if __name__ == "__main__":
    sys.exit(worker_main())
