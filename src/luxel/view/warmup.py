"""Warm-up: every kernel the page can ask the server for, compiled (or loaded) before "ready".

numba compiles a kernel on its first call (tens of seconds on a fresh machine, a fraction
of a second from the on-disk cache, see :mod:`luxel.config`). Without a warm-up the first
server-side frame paid for it, behind a blank canvas. :class:`Warmup` renders each shading
the page offers once, into a small image of frame 0 of the data being viewed, through the
same :class:`~luxel.view.remote.RemoteRenderer` path as the page's requests (so the frame's
acceleration structure, bricks and colours are built then too, and the sRGB/JPEG encoder
runs once), in a background thread; the server answers ``GET /api/status`` with its
progress, and the server-side renderer waits for it.

Steps: the acceleration structure of frame 0; ``phong``; ``phong-shadows``; ``plt`` with
the uint8 codes a bake writes, whole and partial (the partial path also runs the two-pass
Phong + shadows kernel for the particles not baked yet); ``plt`` for every texture
representation the store holds for frame 0 (VQ and PCA have kernels of their own).
"""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np

#: Edge of the warm-up images (pixels): big enough to hit particles, cheap to render.
EDGE = 48


class Warmup:
    """Runs the warm-up of a :class:`RemoteRenderer` (``start()``; ``ready`` is an Event).

    ``state()`` is JSON: ``ready``, ``step`` (what is being compiled or loaded now), ``done``,
    ``total``, ``seconds`` (since the start), ``steps`` (name -> seconds), ``error``.
    """

    def __init__(self, remote, partial: bool = True) -> None:
        self.remote = remote
        self.partial = partial
        self._view: dict | None = None
        self.ready = threading.Event()
        self._t0 = time.perf_counter()
        self._step = "starting"
        self._done = 0
        self._steps: dict[str, float] = {}
        self._error: str | None = None
        self._plan = self._make_plan()

    def _make_plan(self) -> list[tuple[str, Any]]:
        src = self.remote.source
        plan: list[tuple[str, Any]] = [
            ("acceleration structure of frame 0", self._accel),
            ("Phong kernels", lambda: self._render("phong")),
            ("Phong + shadows kernels", lambda: self._render("phong-shadows")),
        ]
        if src.store is not None:  # a Scene has no textures: the page offers no plt
            if self.partial:
                plan.append(("PLT kernels (8-bit textures, partial bake)",
                             lambda: self._fake_plt(True)))
            plan.append(("PLT kernels (8-bit textures)", lambda: self._fake_plt(False)))
            for rep in src.reps(0):
                if rep != "raw":
                    plan.append((f"PLT kernels ({rep})", lambda rep=rep: self._render("plt", rep)))
        return plan

    def start(self) -> "Warmup":
        """Start in a daemon thread."""
        self._t0 = time.perf_counter()
        threading.Thread(target=self.run, name="luxel-warmup", daemon=True).start()
        return self

    def run(self) -> None:
        """Run every step now (in this thread); sets :attr:`ready` even when a step fails."""
        try:
            for name, fn in self._plan:
                self._step = name
                t = time.perf_counter()
                fn()
                self._steps[name] = round(time.perf_counter() - t, 3)
                self._done += 1
        except Exception as exc:  # noqa: BLE001 - the page then shows why; frames still try
            self._error = f"{self._step}: {type(exc).__name__}: {exc}"
        finally:
            self._step = "ready" if self._error is None else "failed"
            self.ready.set()

    def state(self) -> dict[str, Any]:
        """Progress as JSON (see the class)."""
        return {"ready": self.ready.is_set(), "step": self._step, "done": self._done,
                "total": len(self._plan), "seconds": round(time.perf_counter() - self._t0, 2),
                "steps": dict(self._steps), "error": self._error}

    # -- steps ------------------------------------------------------------------------------
    def _request(self, mode: str, rep: str = "raw") -> dict:
        if self._view is None:
            f = self.remote.source.frame(0)
            lo, hi = f.bounds()
            c = 0.5 * (np.asarray(lo, np.float64) + np.asarray(hi, np.float64))
            r = float(np.max(np.linalg.norm(f.positions - c, axis=1) + f.radii)) if len(f) else 1.0
            eye = c + r * 3.0 * np.array([-0.55, 0.7, 0.45])
            self._view = {"eye": eye.tolist(), "target": c.tolist()}
        return {"frame": 0, "mode": mode, "rep": rep, **self._view, "fov": 30, "width": EDGE,
                "height": EDGE, "format": "jpeg"}

    def _accel(self) -> None:
        r = self.remote.renderer(0)
        r.accel  # noqa: B018 - built (and cached on the Renderer) as a side effect
        r.bricks  # noqa: B018

    def _render(self, mode: str, rep: str = "raw") -> None:
        header, _ = self.remote.render(self._request(mode, rep))
        if header.get("error"):
            raise RuntimeError(header["error"])

    def _fake_plt(self, partial: bool) -> None:
        # The kernels a bake's textures need, compiled before any is baked: one uint8
        # texture for particle 0, the rest black (or pending), through Renderer.render.
        from ..rendering import Camera
        from ..rendering.plt import KIND_TABLE, PLTSource

        r = self.remote.renderer(0)
        n = len(r.frame)
        index = np.full(n, -1, np.int32)
        index[0] = 0
        pending = None
        if partial:
            pending = np.ones(n, bool)
            pending[0] = False
        src = PLTSource(KIND_TABLE, n, 16, 0, "warm-up", index,
                        tex=np.full((1, 256), 128, np.uint8), factor=1.0 / 255.0,
                        pending=pending)
        q = self._request("plt")
        cam = Camera(tuple(q["eye"]), tuple(q["target"]), (0.0, 0.0, 1.0), 30.0, EDGE, EDGE)
        r.render(cam, "plt", plts=src, out=np.empty((EDGE, EDGE, 3), np.float32))
