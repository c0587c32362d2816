"""The interactive viewer: a local web server and a WebGL2 page (paper section 4.3).

``luxel view STORE`` (or :func:`serve`) serves the viewer page and the store's arrays as
binary; the page draws every particle as a sphere impostor lit by its precomputed luminance
texture (raw, VQ or PCA, reconstructed in the shader), or by Phong / Phong + shadow map for
comparison. Where the browser has no usable GPU, the same page asks the server to render
frames with the numba ray caster and shows them as a stream of JPEGs. :func:`show` embeds
the viewer in a Jupyter notebook. Details: ``docs/view.md``.
"""

from __future__ import annotations

from typing import Any

from .data import Source, ViewError
from .host import ViewServer, serve
from .server import make_app

__all__ = ["Source", "ViewError", "ViewServer", "make_app", "serve", "show"]


def show(data: Any, height: int = 600, **options: Any):
    """Embed the viewer for a store (path or Store) or a Scene in a Jupyter notebook.

    Starts a background server on 127.0.0.1 (one per data object, reused) and returns an
    anywidget widget showing the viewer page; ``options`` become the page's URL query
    (``mode="phong"``, ``rep="vq4"``, ``render="server"``, ...). Needs ``luxel[notebook]``.
    """
    from .widget import show as _show

    return _show(data, height=height, **options)


from .._lazy import lazy_submodules as _lazy_submodules  # noqa: E402

__getattr__ = _lazy_submodules(globals())
