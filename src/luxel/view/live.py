"""The viewer's background bake: ``luxel view FILE`` bakes while the page is open.

Everything the viewer knows about baking lives in this module (the bake's internals are
refactored elsewhere; the viewer uses only ``luxel bake``'s command line, the store's public
reads ``Store.plt_status`` / ``Store.plts(..., allow_incomplete=True)``, and
:func:`luxel.store.for_file` to make the store beside the file).

* :func:`store_for` makes (or reopens, for the store's resume) the store a file is viewed
  and baked through: ``traj.lammpstrj`` -> ``traj.zarr`` beside it, or ``--store PATH``.
* :class:`LiveBake` runs ``luxel bake STORE --frames K`` in a child process, one frame at a
  time, the frame the page shows first (:meth:`LiveBake.want`), and within the frame the
  chunks of the particles visible in the page's view first (``LiveBake.order``: the child
  is ``python -m luxel.view.live --order C1,C2,... -- bake ...``, which runs ``luxel bake``
  with the store's pending chunks in that order; the textures do not depend on the order). A child process rather than
  a thread: the bake and the server-side renderer both run numba's parallel kernels, and a
  process can be paused (SIGSTOP) while a frame renders and resumed after (SIGCONT), so on
  a 2-core machine an orbit is not slowed by the bake; it may also run at a lower priority
  (``nice``, 0 by default: the pause is what keeps renders fast). Killing the viewer, or the child, loses at most the chunks in flight: each
  finished chunk is written with its done flag, and the next run resumes.
* :func:`partial_textures` reads an unfinished bake: the stored codes plus the (N,) mask of
  particles whose chunk is done, re-read only when the number of done chunks changed.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

#: ``--bake`` choices: the ``luxel bake`` options of each.
MODELS: dict[str, list[str]] = {"ao": ["--model", "ao"], "di": ["--model", "di"]}


def store_for(path: str | os.PathLike[str], store: str | os.PathLike[str] | None = None,
              read_options: dict | None = None, scene=None):
    """The store that particle file ``path`` is viewed and baked through (opened "r+").

    ``store`` defaults to the file's name with ``.zarr`` for its suffix, beside it. An
    existing store of the same scene is reopened (its bake resumes); one of another scene is
    a BakeError naming it (nothing baked is touched). ``scene``: the file already read
    (with ``read_options``), so that it is not read twice.
    """
    from ..store import for_file

    p = Path(path)
    out = Path(store) if store is not None else p.with_name(p.stem + ".zarr")
    if out.resolve() == p.resolve():
        out = p.with_name(p.name + ".zarr")
    return for_file(p, out, read_options, scene=scene)


def has_partial(store) -> bool:
    """Whether a frame of ``store`` holds an unfinished bake (the page may show it)."""
    for k in range(store.n_frames):
        st = store.plt_status(k)
        if st is not None and not st.get("complete"):
            return True
    return False


def frames_to_bake(store) -> list[int]:
    """Frames of ``store`` (a Store) whose bake is missing or unfinished."""
    out = []
    for k in range(store.n_frames):
        st = store.plt_status(k)
        if st is None or not st.get("complete"):
            out.append(k)
    return out


class LiveBake:
    """Bakes the unfinished frames of a store in a child process while the viewer runs.

    Parameters
    ----------
    store : the :class:`luxel.store.Store` (its path is handed to ``luxel bake``)
    model : "ao" or "di" (a key of :data:`MODELS`)
    options : more ``luxel bake`` options (e.g. ``["--samples", "16"]``)
    nice : niceness added to the child (it yields the cores to the server's renders)
    quiet : no progress output from the child
    preview : samples per texel of the preview pass of a gathering DI bake (see
        :mod:`luxel.view.preview`; None: ``PREVIEW_SAMPLES``; 0: no preview); AO and
        path-traced DI have none (their first chunk comes after one chunk of work)
    """

    def __init__(self, store, model: str = "ao", options: "list[str] | tuple[str, ...]" = (),
                 nice: int = 0, quiet: bool = True, preview: int | None = None) -> None:
        from .preview import PREVIEW_SAMPLES, Previews, gathers, preview_options

        if model not in MODELS:
            raise ValueError(f"bake model must be one of {', '.join(MODELS)}, got {model!r}")
        self.store, self.model, self.nice, self.quiet = store, model, int(nice), quiet
        self.options = [str(o) for o in options]
        samples = PREVIEW_SAMPLES if preview is None else int(preview)
        #: the preview's ``luxel bake`` options (None: no preview)
        self.preview_options = (preview_options(self.options, samples)
                                if samples > 0 and gathers(model, self.options) else None)
        self.preview_samples = samples if self.preview_options is not None else 0
        self._previews = Previews(store)
        self._ahead: list[subprocess.Popen] = []  # the kernels compiled ahead
        self._what: str | None = None  # "preview" or "bake": what the child does
        self._lock = threading.Lock()
        self._want: int | None = None
        self._proc: subprocess.Popen | None = None
        self._frame: int | None = None  # the frame the child bakes
        self._paused = 0
        self._stopped = False
        self._thread: threading.Thread | None = None
        self._failed: dict[int, str] = {}
        self.started: float | None = None
        #: ``order(k, chunk_size)``: frame k's chunks, those to bake first first (None: in
        #: index order); asked each time a child starts on a frame.
        self.order: Callable[[int, int], Sequence[int] | None] | None = None
        self._order: dict[int, list[int]] = {}  # the order each frame's child was given

    # -- control ------------------------------------------------------------------------
    def start(self, after: threading.Event | None = None) -> "LiveBake":
        """Start baking in the background (returns at once); ``after``: the bake's
        processes start once it is set (the viewer's first frame: they would take the
        cores from its compiling)."""
        self.started = time.time()
        self._thread = threading.Thread(target=self._run, args=(after,), name="luxel-live-bake",
                                        daemon=True)
        self._thread.start()
        return self

    def _run(self, after: threading.Event | None) -> None:
        from .preview import cold, spawn_ahead

        try:
            while after is not None and not after.wait(0.2):
                if self._stopped:
                    return
            # A gathering DI bake on a fresh machine: its gather kernel compiles in a second
            # process while the first child compiles the path tracer (luxel.view.preview).
            kernels = [c for c in cold(self.model, self.options) if c == "gather"]
            k = self._next_frame()
            if kernels and k is not None and not self._stopped:
                procs = spawn_ahead(self.store.path, k, self.model, self.options, kernels,
                                    self.nice)
                with self._lock:
                    self._ahead = procs
                    if self._paused:
                        self._signal_locked(signal.SIGSTOP)
            self._loop()
        finally:
            self._previews.close()

    def want(self, k: int) -> None:
        """Bake frame ``k`` next (the page moved to it); a child baking another frame is
        stopped (its finished chunks are kept) and restarted on ``k``."""
        with self._lock:
            if self._want == int(k):  # asked with every frame the page renders: cheap
                return
            self._want = int(k)
            proc, frame = self._proc, self._frame
        if proc is not None and frame is not None and frame != k and k in frames_to_bake_one(
                self.store, k):
            with self._lock:
                self._signal_locked(signal.SIGTERM, ahead=False)

    @contextlib.contextmanager
    def paused(self) -> Iterator[None]:
        """While inside, the child is stopped (SIGSTOP), so a frame renders on every core."""
        with self._lock:
            self._paused += 1
            if self._paused == 1:
                self._signal_locked(signal.SIGSTOP)
        try:
            yield
        finally:
            with self._lock:
                self._paused -= 1
                if self._paused == 0:
                    self._signal_locked(signal.SIGCONT)

    def wait(self, timeout: float | None = None) -> bool:
        """Wait until every frame is baked (or the bake gave up); True when all are baked."""
        if self._thread is not None:
            self._thread.join(timeout)
        return not frames_to_bake(self.store)

    def stop(self) -> None:
        """Stop the child (what it finished is in the store) and the background thread."""
        self._stopped = True
        self._signal(signal.SIGTERM)
        for proc in [self._proc, *self._ahead]:
            if proc is not None:
                try:
                    proc.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    proc.kill()
        if self._thread is not None:
            self._thread.join(timeout=5)
        self._previews.close()

    def _signal(self, sig: int) -> None:
        with self._lock:
            self._signal_locked(sig)

    def _signal_locked(self, sig: int, ahead: bool = True) -> None:
        """Signal the child (and the compile-ahead processes unless ``ahead`` is False)."""
        for p in [self._proc, *(self._ahead if ahead else ())]:
            if p is not None and p.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    p.send_signal(sig)
                    if sig == signal.SIGTERM:
                        p.send_signal(signal.SIGCONT)  # a stopped process must run to exit

    # -- the loop -----------------------------------------------------------------------
    def _next_frame(self) -> int | None:
        todo = [k for k in frames_to_bake(self.store) if k not in self._failed]
        if not todo:
            return None
        with self._lock:
            w = self._want
        return w if w in todo else todo[0]

    def _next_frame_locked(self) -> int | None:
        """:meth:`_next_frame` with ``self._lock`` held."""
        todo = [k for k in frames_to_bake(self.store) if k not in self._failed]
        if not todo:
            return None
        return self._want if self._want in todo else todo[0]

    def chunk_size(self, k: int) -> int:
        """Particles per chunk of frame ``k``'s bake (the store's, once begun; else what the
        child will use)."""
        st = self.store.plt_status(k)
        if st is not None and st.get("chunk_size"):
            return int(st["chunk_size"])
        if "--chunk-size" in self.options:
            return int(self.options[self.options.index("--chunk-size") + 1])
        from ..baking.store import CHUNK_SIZE

        return int(CHUNK_SIZE)

    def _wants_preview(self, k: int) -> bool:
        """Whether frame ``k`` is previewed first: a gathering DI bake with no final chunk
        of the frame done, whose preview is not complete (or failed)."""
        if self.preview_options is None or k in self._previews.failed:
            return False
        st = self.store.plt_status(k)
        if st is not None and int(st.get("chunks_done", 0)):
            return False
        pst = self._previews.status(k)
        return pst is None or not pst.get("complete")

    def _command(self, k: int, what: str = "bake") -> list[str]:
        if what == "preview":
            assert self.preview_options is not None
            # The real bake's chunking: its chunks replace the preview's one for one.
            bake = ["bake", str(self._previews.path(k)), "--frames", "0", *MODELS[self.model],
                    *self.preview_options, "--chunk-size", str(self.chunk_size(k)), "--quiet"]
        else:
            bake = ["bake", str(self.store.path), "--frames", str(k), *MODELS[self.model],
                    *self.options] + (["--quiet"] if self.quiet else [])
        order = None
        if self.order is not None:
            try:
                order = self.order(k, self.chunk_size(k))
            except Exception:  # noqa: BLE001 - the order is a nicety: index order then
                order = None
        if not order:
            return [sys.executable, "-m", "luxel.cli", *bake]
        self._order[k] = [int(c) for c in order]
        return [sys.executable, "-m", "luxel.view.live", "--order",
                ",".join(map(str, self._order[k])), "--", *bake]

    def _loop(self) -> None:
        while not self._stopped:
            k = self._next_frame()
            if k is None:
                return
            nice = self.nice

            def lower() -> None:  # in the child, before exec
                os.nice(nice)
                with contextlib.suppress(Exception):  # Linux: die with the viewer
                    import ctypes

                    # SIGKILL, not SIGTERM: a child stopped (paused) when the viewer dies
                    # would keep SIGTERM pending forever. The bake is safe against kill -9.
                    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)

            out = subprocess.DEVNULL if self.quiet else None
            what = "preview" if self._wants_preview(k) else "bake"
            try:
                # not under the lock: the order renders a small view
                cmd = self._command(k, what)
            except Exception:  # noqa: BLE001 - the preview store could not be made
                if what != "preview":
                    raise
                self._previews.failed.add(k)
                continue
            with self._lock:
                if self._stopped:
                    return
                if self._want is not None and self._want != k:
                    # The page moved while the command was made (want() saw no child to
                    # stop): choose again rather than bake the frame it left first.
                    if self._next_frame_locked() != k:
                        continue
                self._frame, self._what = k, what
                self._proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.PIPE,
                                              preexec_fn=lower)
                if self._paused:
                    self._signal_locked(signal.SIGSTOP)
            _, err = self._proc.communicate()
            rc = self._proc.returncode
            with self._lock:
                self._proc, self._frame, self._what = None, None, None
            if what == "preview":
                if rc != 0 and rc != -signal.SIGTERM and not self._stopped:
                    self._previews.failed.add(k)  # no preview then: the real bake goes on
                continue
            if not frames_to_bake_one(self.store, k):
                self._previews.drop(k)  # the real textures everywhere now
            if rc != 0 and rc != -signal.SIGTERM and not self._stopped:
                # A bake that fails (e.g. another bake's parameters already in the store)
                # is reported on the page, not retried forever.
                self._failed[k] = (err or b"").decode(errors="replace").strip()[-500:] or f"exit {rc}"

    # -- what the page shows ------------------------------------------------------------
    def status(self) -> dict[str, Any]:
        """JSON: ``model``, ``baking`` (frame or None), ``paused``, ``frames``: per frame
        ``chunks_done``, ``n_chunks``, ``complete``, and ``error`` where a bake failed."""
        frames = []
        for k in range(self.store.n_frames):
            st = self.store.plt_status(k)
            d: dict[str, Any] = {"chunks_done": 0, "n_chunks": None, "complete": False}
            if st is not None:
                d.update(chunks_done=int(st["chunks_done"]), n_chunks=int(st["n_chunks"]),
                         complete=bool(st["complete"]))
                if st.get("prepass"):
                    d["prepass_chunks_done"] = int(st.get("prepass_chunks_done", 0))
            pst = None if d["complete"] else self._previews.status(k)
            if pst is not None:  # the preview, held apart: chunks not replaced yet
                d["preview_chunks_done"] = int(pst["chunks_done"])
                d["preview_samples"] = self.preview_samples
                if d["n_chunks"] is None:
                    d["n_chunks"] = int(pst["n_chunks"])
            if k in self._failed:
                d["error"] = self._failed[k]
            frames.append(d)
        return {"model": self.model, "baking": self._frame, "doing": self._what,
                "compiling": sum(p.poll() is None for p in self._ahead),
                "paused": self._paused > 0,
                "order": {str(k): v[:8] for k, v in self._order.items()},
                "running": self._thread is not None and self._thread.is_alive(),
                "seconds": None if self.started is None else round(time.time() - self.started, 1),
                "frames": frames}


class OrderedWriter:
    """A :class:`~luxel.store.BakeWriter` whose ``pending()`` lists its chunks in a given
    order (chunks not in it last, in index order); everything else is the writer's."""

    def __init__(self, writer, order: Sequence[int]) -> None:
        self._writer = writer
        self._rank = {int(c): i for i, c in enumerate(order)}

    def __getattr__(self, name: str) -> Any:
        return getattr(self._writer, name)

    def pending(self) -> list[int]:
        """The chunks still to bake, in the order given."""
        big = len(self._rank)
        return sorted(self._writer.pending(), key=lambda c: (self._rank.get(c, big), c))


def bake_child(argv: Sequence[str]) -> int:
    """``python -m luxel.view.live --order C1,C2,... -- bake STORE --frames K ...``: ``luxel
    bake`` with frame K's pending chunks in that order (chunk order does not change the
    textures: each chunk is a pure function of the scene, the recipe and its range)."""
    import argparse

    from ..store import Store

    argv = list(argv)
    sep = argv.index("--") if "--" in argv else len(argv)
    ap = argparse.ArgumentParser(prog="python -m luxel.view.live")
    ap.add_argument("--order", default="")
    a = ap.parse_args(argv[:sep])
    order = [int(c) for c in a.order.split(",") if c.strip()]
    begin = Store.begin_bake

    def ordered(self, frame, *args, **kw):
        return OrderedWriter(begin(self, frame, *args, **kw), order)

    Store.begin_bake = ordered  # this process only: it exists to run this one bake
    from ..cli import main

    return main(argv[sep + 1:])


def frames_to_bake_one(store, k: int) -> list[int]:
    """``[k]`` if frame ``k``'s bake is unfinished, else ``[]``."""
    st = store.plt_status(k)
    return [k] if st is None or not st.get("complete") else []


class PartialTextures:
    """The textures of one frame of an unfinished bake, as the viewer serves them.

    ``codes`` (N, res, res) as stored (uint8 codes or float16), ``done`` (N,) bool (a
    texture to show: the real bake's, or the preview's where the real one has none),
    ``status`` the store's ``plt_status`` (the preview's before the real bake begins),
    ``state`` (n_chunks,) uint8 per chunk: 0 pending, 1 preview, 2 baked; made by
    :func:`partial_textures`.
    """

    def __init__(self, codes: np.ndarray, done: np.ndarray, status: dict,
                 state: np.ndarray | None = None) -> None:
        self.codes, self.done, self.status = codes, done, status
        cs = int(status["chunk_size"])
        self.state = (np.where(done[::cs], 2, 0).astype(np.uint8) if state is None else state)
        self._plt = None

    @property
    def factor(self) -> float:
        """T per stored unit."""
        return float(self.status["scale"]) / 255.0 if self.status["dtype"] == "uint8" else 1.0

    def plt_source(self):
        """The :class:`luxel.rendering.PLTSource` of these textures, pending where not done."""
        if self._plt is None:
            from .._sphere import PARAMETRIZATIONS
            from ..rendering.plt import KIND_TABLE, PLTSource

            n, res = self.codes.shape[0], self.codes.shape[1]
            tex = self.codes.reshape(n, res * res)
            if tex.dtype != np.uint8:
                tex = tex.astype(np.float32)
            index = np.where(self.done, np.arange(n, dtype=np.int32), -1).astype(np.int32)
            param = PARAMETRIZATIONS[str(self.status["params"].get("parametrization", "latlong"))]
            self._plt = PLTSource(KIND_TABLE, n, res, param, "raw (baking)", index,
                                  tex=np.ascontiguousarray(tex), factor=self.factor,
                                  pending=~self.done)
        return self._plt


_CACHE: dict[tuple[str, int], tuple[tuple, PartialTextures]] = {}
_CACHE_LOCK = threading.Lock()


def bake_status(store, k: int) -> dict | None:
    """Frame ``k``'s ``plt_status``, or, before its real bake begins, that of its preview
    (:mod:`luxel.view.preview`) once the preview has begun; None when neither."""
    st = store.plt_status(k)
    if st is not None:
        return st
    from .preview import preview_status

    pst = preview_status(store, k)
    # Never "complete": only the real bake's end is (the page then loads the final set).
    return None if pst is None else dict(pst, complete=False)


def partial_textures(store, k: int) -> PartialTextures | None:
    """Frame ``k``'s unfinished bake (None when it has none or it is complete), with its
    preview where the real bake has no chunk yet, re-read from the stores only when their
    done chunks changed (a read is ~0.3 s at 0.5M particles)."""
    from .preview import preview_textures, stamp as preview_stamp

    st = store.plt_status(k)
    if st is not None and st.get("complete"):
        return None
    pv_stamp = preview_stamp(store, k)
    if st is None and pv_stamp is None:
        return None
    key = (str(store.path), k)
    stamp = (None if st is None else (st.get("created"), st.get("bake_id"),
                                      int(st["chunks_done"])), pv_stamp)
    with _CACHE_LOCK:
        hit = _CACHE.get(key)
        if hit is not None and hit[0] == stamp:
            return hit[1]
    pv = preview_textures(store, k, st)
    if st is None and pv is None:
        return None
    if st is not None:
        baked = store.plts(k, allow_incomplete=True, decode=False)
        codes, done = baked.textures, np.asarray(baked.done, bool)
        cs = int(st["chunk_size"])
        state = np.where(done[::cs], 2, 0).astype(np.uint8)
        if pv is not None:
            pcodes, pdone, _ = pv
            use = pdone & ~done
            if use.any():
                codes = np.where(use[:, None, None], pcodes, codes)
                state[(pdone[::cs] & ~done[::cs])] = 1
                done = done | pdone
        pt = PartialTextures(codes, done, st, state)
    else:
        codes, done, pst = pv
        cs = int(pst["chunk_size"])
        pt = PartialTextures(codes, done, pst, np.where(done[::cs], 1, 0).astype(np.uint8))
    with _CACHE_LOCK:
        for old in [c for c in _CACHE if c[0] == key[0] and c != key and len(_CACHE) >= 2]:
            del _CACHE[old]
        _CACHE[key] = (stamp, pt)
    return pt


if __name__ == "__main__":
    sys.exit(bake_child(sys.argv[1:]))
