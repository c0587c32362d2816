"""Public submodules as attributes of their package, imported on first use (PEP 562).

``luxel.rendering.camera_path.load_camera_path`` then works after a bare ``import luxel``,
without importing every module of every stage up front (``import luxel`` stays as fast).
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable
from typing import Any


def lazy_submodules(namespace: dict[str, Any]) -> Callable[[str], Any]:
    """A module ``__getattr__`` for the package whose globals are ``namespace``: a public
    submodule's name imports and returns it; anything else is an AttributeError."""
    name = namespace["__name__"]
    path = namespace["__path__"]
    subs: set[str] | None = None

    def __getattr__(attr: str) -> Any:
        nonlocal subs
        if subs is None:
            subs = {m.name for m in pkgutil.iter_modules(path) if not m.name.startswith("_")}
        if attr in subs:
            return importlib.import_module(f"{name}.{attr}")
        raise AttributeError(f"module {name!r} has no attribute {attr!r}")

    return __getattr__
