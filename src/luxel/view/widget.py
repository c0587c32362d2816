"""``luxel.show``: the viewer inside a Jupyter notebook, as an anywidget.

The widget is an iframe onto the same viewer page, served by a background
:class:`~luxel.view.ViewServer` on 127.0.0.1 (one per store or scene, reused across calls and
stopped with the kernel). The notebook's browser must reach that address: true for a local
Jupyter; for a remote one, forward the port (``ssh -L``) or run ``luxel view`` there instead.
"""

from __future__ import annotations

import atexit
import threading
from pathlib import Path
from typing import Any
from urllib.parse import urlencode

from .host import ViewServer

_SERVERS: dict[Any, ViewServer] = {}
_LOCK = threading.Lock()

_ESM = """
function render({ model, el }) {
  const frame = document.createElement("iframe");
  frame.style.width = "100%";
  frame.style.border = "1px solid #ccc";
  const update = () => {
    frame.src = model.get("url");
    frame.style.height = model.get("height") + "px";
  };
  update();
  model.on("change:url", update);
  model.on("change:height", update);
  el.appendChild(frame);
}
export default { render };
"""


def _key(data: Any) -> Any:
    if isinstance(data, (str, Path)):
        return ("path", str(Path(data).resolve()))
    path = getattr(data, "path", None)
    return ("path", str(Path(path).resolve())) if path is not None else ("obj", id(data))


def server_for(data: Any) -> ViewServer:
    """The running background server for ``data`` (started on first use)."""
    key = _key(data)
    with _LOCK:
        srv = _SERVERS.get(key)
        if srv is None:
            srv = ViewServer(data).start()
            _SERVERS[key] = srv
        return srv


def shutdown() -> None:
    """Stop every background viewer server started by :func:`show`."""
    with _LOCK:
        for srv in _SERVERS.values():
            srv.stop()
        _SERVERS.clear()


atexit.register(shutdown)


def show(data: Any, height: int = 600, **options: Any):
    """An anywidget showing the viewer for ``data`` (store path, Store, Scene or Frame).

    ``options`` become the page's query (``mode="phong"``, ``rep="vq4"``, ``render="server"``,
    ``color="crack_distance"``, ``cmap="magma"``, ``frame=3``).
    """
    import anywidget
    import traitlets

    class LuxelViewer(anywidget.AnyWidget):
        _esm = traitlets.Unicode(_ESM).tag(sync=True)
        url = traitlets.Unicode("").tag(sync=True)
        height = traitlets.Int(600).tag(sync=True)

    srv = server_for(data)
    query = urlencode({k: v for k, v in options.items() if v is not None})
    return LuxelViewer(url=srv.url + (f"?{query}" if query else ""), height=int(height))
