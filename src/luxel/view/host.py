"""The viewer's server as a running thing: :class:`ViewServer` (the app of server.py in a
uvicorn thread, with its kernel warm-up and its background bake) and :func:`serve`, the
front door of ``luxel view`` and ``luxel.view.serve``."""

from __future__ import annotations

import socket
import threading
import webbrowser
from typing import TYPE_CHECKING, Any

from ..errors import LuxelError
from .data import Source
from .remote import RemoteRenderer
from .server import LOOPBACK, make_app

if TYPE_CHECKING:
    from .live import LiveBake


class ViewServer:
    """A running viewer server in a background thread (``url``, ``stop()``, context manager)."""

    def __init__(self, data: Any, host: str = "127.0.0.1", port: int = 0,
                 bake: str | None = None, bake_options: tuple[str, ...] = (),
                 warm_workers: "list | tuple" = (), prebuilt: "dict | None" = None) -> None:
        import uvicorn

        from .warmup import Warmup

        self.source = data if isinstance(data, Source) else Source(data)
        self.bake: LiveBake | None = None
        partial = False  # may the page ask for a partial bake's textures?
        if self.source.store is not None:
            from .live import LiveBake, frames_to_bake, has_partial

            if bake is not None and frames_to_bake(self.source.store):
                self.bake = LiveBake(self.source.store, bake, bake_options)
            partial = self.bake is not None or has_partial(self.source.store)
        self.warmup = Warmup(RemoteRenderer(self.source, prebuilt), partial=partial,
                             started=warm_workers)
        if self.bake is not None:  # the chunks visible in the page's view first
            self.bake.order = self.warmup.remote.visible_chunks
        fam = socket.AF_INET6 if ":" in host else socket.AF_INET
        self._sock = socket.socket(fam, socket.SOCK_STREAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._sock.bind((host, port))
        self.host, self.port = host, self._sock.getsockname()[1]
        # Listening at once: a browser opened before uvicorn runs waits instead of failing.
        self._sock.listen(128)
        loop = host in LOOPBACK
        app = make_app(self.source, loopback_only=loop, warmup=self.warmup, bake=self.bake)
        config = uvicorn.Config(app, log_level="warning", ws="websockets-sansio", lifespan="off",
                                timeout_graceful_shutdown=1)
        self._server = uvicorn.Server(config)
        self._thread: threading.Thread | None = None
        self._stopping = False

    @property
    def url(self) -> str:
        """The viewer page's address."""
        h = "127.0.0.1" if self.host in ("0.0.0.0", "") else self.host
        h = f"[{h}]" if ":" in h else h
        return f"http://{h}:{self.port}/"

    def _begin(self) -> None:
        # The first frame's kernels first, then the bake (it would take half the cores from
        # the compiler): from when Phong + shadows can be drawn, beside the PLT shader's
        # compiling (one worker: the other core is free); the fused kernels after the bake's
        # (warmup.LATE_NICE, luxel.view.preview).
        self.warmup.start()
        if self.bake is not None and not self._stopping:
            self.bake.start(after=self.warmup.phong)

    def start(self) -> "ViewServer":
        """Serve in a daemon thread; returns once the server accepts connections (the
        warm-up and the bake go on in the background: ``warmup.ready``)."""
        self._begin()
        self._thread = threading.Thread(target=self._server.run,
                                        kwargs={"sockets": [self._sock]}, daemon=True)
        self._thread.start()
        for _ in range(500):
            if self._server.started:
                break
            if not self._thread.is_alive():
                raise LuxelError(f"the viewer server on {self.url} failed to start")
            threading.Event().wait(0.01)
        return self

    def run(self) -> None:
        """Serve in this thread until interrupted (Ctrl-C)."""
        self._begin()
        try:
            self._server.run(sockets=[self._sock])
        finally:
            self._stop_bake()

    def _stop_bake(self) -> None:
        self._stopping = True
        self.warmup.stop()
        if self.bake is not None:
            self.bake.stop()

    def stop(self) -> None:
        """Stop serving (and the background bake: what it finished is kept) and wait."""
        self._stop_bake()
        self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout=5)
        self._sock.close()

    def __enter__(self) -> "ViewServer":
        return self.start() if self._thread is None else self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def serve(store_path: Any, host: str = "127.0.0.1", port: int = 0, open_browser: bool = True,
          block: bool = True, query: str = "", bake: str | None = None,
          bake_options: tuple[str, ...] = (), warm_workers: "list | tuple" = (),
          prebuilt: "dict | None" = None) -> ViewServer:
    """Serve the viewer for a store (path or Store) or a Scene on ``host:port``.

    Parameters
    ----------
    store_path : path to a luxel store, a :class:`luxel.store.Store`, or a :class:`luxel.Scene`
    host : address to bind (default loopback only; ``0.0.0.0`` exposes it to the network)
    port : TCP port, 0 = any free port
    open_browser : open the page in the default browser
    block : serve until Ctrl-C (True) or return the running :class:`ViewServer` at once
    query : appended to the page's address (e.g. ``"mode=phong"``)
    bake : "ao" or "di": bake the store's unfinished frames in the background while serving
        (resuming what an earlier run baked); None: show what is baked
    bake_options : more ``luxel bake`` options for that bake
    warm_workers : warm-up workers started already (:func:`luxel.view.warmup.prestart`)
    prebuilt : frame -> Future of (acceleration structure, bricks) being built already
        (:func:`luxel.view.warmup.prebuild`)

    Returns
    -------
    the :class:`ViewServer` (stopped when ``block``; running otherwise)
    """
    srv = ViewServer(store_path, host, port, bake=bake, bake_options=bake_options,
                     warm_workers=warm_workers, prebuilt=prebuilt)
    url = srv.url + (f"?{query}" if query else "")
    print(f"luxel view: {srv.source.name} at {url} (Ctrl-C to stop)", flush=True)

    def report() -> None:
        srv.warmup.first.wait()
        first = srv.warmup.state()["seconds"]
        if not srv.warmup.ready.is_set():
            print(f"luxel view: first frames after {first:.1f} s; faster kernels compiling in "
                  "the background", flush=True)
        srv.warmup.ready.wait()
        st = srv.warmup.state()
        what = f"failed: {st['error']}" if st["error"] else "kernels compiled or loaded"
        more = ""
        if srv.bake is not None:
            more = f"; baking {srv.bake.model} into {srv.source.store.path} in the background"
        print(f"luxel view: ready in {st['seconds']:.1f} s ({what}; first frames after "
              f"{first:.1f} s){more}", flush=True)

    threading.Thread(target=report, daemon=True).start()
    if open_browser:
        threading.Timer(0.5, lambda: webbrowser.open(url)).start()
    if not block:
        return srv.start()
    try:
        srv.run()
    except KeyboardInterrupt:
        pass
    finally:
        srv._sock.close()
    return srv
