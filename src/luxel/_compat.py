"""Old spellings of renamed modules, kept working for one release (0.3) with a DeprecationWarning.

luxel 0.3 renamed the subpackages whose names the friendly top-level functions shadowed
(``luxel.bake`` -> :mod:`luxel.baking`, ``luxel.render`` -> :mod:`luxel.rendering`) and the
modules whose names their own functions shadowed (``luxel.compress.vq`` ->
:mod:`luxel.compress.quantization`, ``.pca`` -> ``.principal``, ``.cull`` -> ``.culling``,
``luxel.render.diff`` -> :mod:`luxel.rendering.comparison`).

So that code written for 0.2 keeps running for one release:

* Each old module name is a *callable* module object, registered in ``sys.modules`` when
  luxel is imported: calling it is the function of that name (no warning: ``luxel.render(...)``
  and ``luxel.compress.vq(...)`` are the spellings to keep); reading an attribute
  (``luxel.bake.bake_to_store``) forwards to the new module with a DeprecationWarning.
  Being in ``sys.modules`` already, ``import luxel.compress.vq`` or ``from luxel.bake import
  X`` never makes the import system replace a function by a module. The objects pickle and
  copy as the function they stand for.
* ``import luxel.bake.models`` / ``from luxel.render.colors import ...`` (any submodule) are
  answered by a meta-path finder with the new module object itself (one module, one set of
  classes), with a DeprecationWarning.
* Names that 0.2 exported and 0.3 moved or replaced (:data:`MOVED`) forward to their new
  home, with a DeprecationWarning.

Remove this module (and its registration at the end of ``luxel/__init__.py``) in luxel 0.4.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import types
import warnings
from typing import Any

#: Old package prefix -> new one (every submodule follows).
PACKAGES = {"luxel.bake": "luxel.baking", "luxel.render": "luxel.rendering"}
#: Old module -> (new module, "module:function" whose name it shared, called by the alias).
MODULES = {
    "luxel.bake": ("luxel.baking", "luxel.baking:bake"),
    "luxel.render": ("luxel.rendering", "luxel.rendering:render"),
    "luxel.render.diff": ("luxel.rendering.comparison", "luxel.rendering:diff"),
    "luxel.compress.vq": ("luxel.compress.quantization", "luxel.compress:vq"),
    "luxel.compress.pca": ("luxel.compress.principal", "luxel.compress:pca"),
    "luxel.compress.cull": ("luxel.compress.culling", "luxel.compress:cull"),
}
#: Names of an old module that moved elsewhere: old module -> name -> ("module:name" of what
#: answers it, the spelling to use instead).
MOVED = {
    "luxel.bake": {"prepare_store": ("luxel.cli.bake:prepare_store",
                                     "luxel.store.for_file (or luxel.cli.bake.prepare_store)")},
    "luxel.render": {"accel_for": ("luxel._compat:accel_for",
                                   "luxel.rendering.renderer_for(frame).accel"),
                     "bricks_for": ("luxel._compat:bricks_for",
                                    "luxel.rendering.renderer_for(frame).bricks")},
}
#: The release that removes the old spellings.
REMOVED_IN = "0.4"


def _warn(old: str, new: str, stacklevel: int = 3) -> None:
    warnings.warn(f"{old} is deprecated since luxel 0.3 and goes in {REMOVED_IN}; use {new}",
                  DeprecationWarning, stacklevel=stacklevel)


def _resolve(spec: str) -> Any:
    mod, name = spec.split(":")
    return getattr(importlib.import_module(mod), name)


def accel_for(frame):
    """0.2's ``luxel.render.accel_for``: the frame's acceleration structure (now
    ``luxel.rendering.renderer_for(frame).accel``)."""
    from .rendering import renderer_for

    return renderer_for(frame).accel


def bricks_for(frame):
    """0.2's ``luxel.render.bricks_for``: the frame's splatting bricks (now
    ``luxel.rendering.renderer_for(frame).bricks``)."""
    from .rendering import renderer_for

    return renderer_for(frame).bricks


class CallableModule(types.ModuleType):
    """A deprecated module name that is also the function of the same name.

    Calling it calls the function (no warning); ``alias.NAME`` is ``new.NAME`` (a
    DeprecationWarning), importing ``new.NAME`` when it is a submodule not yet imported. The
    function is found on first use (``"module:function"``), so registering the alias imports
    nothing.
    """

    def __init__(self, old: str, new: str, function: str) -> None:
        super().__init__(old)
        d = self.__dict__
        d["_new"], d["_spec"] = new, function
        d["__path__"] = []  # a package: `import old.sub` reaches the finder
        d["__spec__"] = importlib.machinery.ModuleSpec(old, None, is_package=True)

    def _fn(self):
        d = self.__dict__
        if "_function" not in d:
            d["_function"] = _resolve(d["_spec"])
        return d["_function"]

    def __call__(self, *args, **kwargs):
        return self._fn()(*args, **kwargs)

    # inspect.signature(), help() and copies see the function.
    @property
    def __wrapped__(self):
        return self._fn()

    @property
    def __doc__(self):  # type: ignore[override]
        return self._fn().__doc__

    def __reduce__(self):
        return (_resolve, (self.__dict__["_spec"],))

    def __copy__(self):
        return self

    def __deepcopy__(self, memo):
        return self

    def __getattr__(self, name: str):
        if name.startswith("_"):  # dunders and private names are not old public spellings
            raise AttributeError(name)
        new = self.__dict__["_new"]
        moved = MOVED.get(self.__name__, {}).get(name)
        if moved is not None:
            _warn(f"{self.__name__}.{name}", moved[1])
            return _resolve(moved[0])
        _warn(f"{self.__name__}.{name}", f"{new}.{name}")
        mod = importlib.import_module(new)
        try:
            return getattr(mod, name)
        except AttributeError:
            try:
                return importlib.import_module(f"{new}.{name}")
            except ModuleNotFoundError:
                raise AttributeError(f"module {new!r} has no attribute {name!r}") from None

    def __dir__(self) -> list[str]:
        # Only what is really here: listing the new module's names would make help() and
        # inspect.getmembers() warn once per name.
        return sorted(self.__dict__)

    def __repr__(self) -> str:
        old = self.__name__
        return (f"<function {old} (also the deprecated module name of "
                f"{self.__dict__['_new']})>")


def _new_name(old: str) -> str | None:
    for o, n in PACKAGES.items():
        if old.startswith(o + "."):
            return n + old[len(o):]
    return None


class _Loader(importlib.abc.Loader):
    def __init__(self, new: str) -> None:
        self.new = new

    def create_module(self, spec):  # noqa: D102 - the default module, replaced below
        return None

    def exec_module(self, module: types.ModuleType) -> None:
        old = module.__spec__.name  # type: ignore[union-attr]
        _warn(old, self.new, stacklevel=4)
        # The import system returns what sys.modules holds after exec_module: the new module
        # itself, so that old and new spellings share one module and one set of classes.
        sys.modules[old] = importlib.import_module(self.new)


class _Finder(importlib.abc.MetaPathFinder):
    """Answers imports of the old dotted submodule names (see the module docstring)."""

    def find_spec(self, fullname: str, path=None, target=None):
        if fullname in MODULES:  # removed from sys.modules by someone: register it again
            return importlib.machinery.ModuleSpec(fullname, _AliasLoader(), is_package=True)
        new = _new_name(fullname)
        if new is None:
            return None
        return importlib.machinery.ModuleSpec(fullname, _Loader(new))


class _AliasLoader(importlib.abc.Loader):
    def create_module(self, spec):  # noqa: D102
        return None

    def exec_module(self, module: types.ModuleType) -> None:
        old = module.__spec__.name  # type: ignore[union-attr]
        sys.modules[old] = CallableModule(old, *MODULES[old])


def install(package: types.ModuleType) -> None:
    """Register the finder and the callable old module names (once); ``luxel.bake`` and
    ``luxel.render`` become the package's attributes."""
    if not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.insert(0, _Finder())
    for old, (new, fn) in MODULES.items():
        if not isinstance(sys.modules.get(old), CallableModule):
            sys.modules[old] = CallableModule(old, new, fn)
    for old in PACKAGES:
        setattr(package, old.rsplit(".", 1)[1], sys.modules[old])
