"""Old spellings of renamed modules, kept working for one release (0.3) with a DeprecationWarning.

luxel 0.3 renamed the subpackages whose names the friendly top-level functions shadowed
(``luxel.bake`` -> :mod:`luxel.baking`, ``luxel.render`` -> :mod:`luxel.rendering`) and the
modules whose names their own functions shadowed (``luxel.compress.vq`` ->
:mod:`luxel.compress.quantization`, ``.pca`` -> ``.principal``, ``.cull`` -> ``.culling``,
``luxel.render.diff`` -> :mod:`luxel.rendering.comparison`).

So that code written for 0.2 keeps running for one release:

* ``luxel.bake`` and ``luxel.render`` are *callable* module objects: calling them is the
  top-level function (no warning: that is the spelling to keep); reading an attribute
  (``luxel.bake.bake_to_store``) forwards to the new module with a DeprecationWarning.
  Being modules in ``sys.modules``, ``import luxel.bake`` and ``from luxel.bake import X``
  work too, and an import can no longer replace the function by the module.
* ``import luxel.bake.models`` / ``from luxel.render.colors import ...`` (any submodule) are
  answered by a meta-path finder with the new module object itself (one module, one set
  of classes), with a DeprecationWarning.

Remove this module (and its two registrations in ``luxel/__init__.py``) in luxel 0.4.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import inspect
import sys
import types
import warnings
from collections.abc import Callable

#: Old package prefix -> new one (every submodule follows).
PACKAGES = {"luxel.bake": "luxel.baking", "luxel.render": "luxel.rendering"}
#: Old module -> (new module, "module:function" whose name it shared, called by the alias).
MODULES = {
    "luxel.render.diff": ("luxel.rendering.comparison", "luxel.rendering:diff"),
    "luxel.compress.vq": ("luxel.compress.quantization", "luxel.compress:vq"),
    "luxel.compress.pca": ("luxel.compress.principal", "luxel.compress:pca"),
    "luxel.compress.cull": ("luxel.compress.culling", "luxel.compress:cull"),
}
#: Names of an old module that moved elsewhere (old module -> name -> "module:name").
MOVED = {"luxel.bake": {"prepare_store": "luxel.cli.bake:prepare_store"}}
#: The release that removes the old spellings.
REMOVED_IN = "0.4"


def _warn(old: str, new: str) -> None:
    warnings.warn(f"{old} is deprecated since luxel 0.3 and goes in {REMOVED_IN}; use {new}",
                  DeprecationWarning, stacklevel=3)


class CallableModule(types.ModuleType):
    """A deprecated module name that is also the function of the same name.

    Calling it calls ``function`` (no warning); ``alias.NAME`` is ``new.NAME`` (a
    DeprecationWarning), importing ``new.NAME`` when it is a submodule not yet imported.
    """

    def __init__(self, old: str, new: str, function: Callable) -> None:
        super().__init__(old, function.__doc__)
        self.__dict__["_new"] = new
        self.__dict__["_function"] = function
        self.__wrapped__ = function  # inspect.signature and help() see the function
        self.__path__: list[str] = []  # a package: `import old.sub` reaches the finder

    def __call__(self, *args, **kwargs):
        return self.__dict__["_function"](*args, **kwargs)

    def __getattr__(self, name: str):
        if name.startswith("__") and name.endswith("__"):
            raise AttributeError(name)
        new = self.__dict__["_new"]
        moved = MOVED.get(self.__name__, {}).get(name)
        if moved is not None:
            mod, attr = moved.split(":")
            _warn(f"{self.__name__}.{name}", f"{mod}.{attr}")
            return getattr(importlib.import_module(mod), attr)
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
        return dir(importlib.import_module(self.__dict__["_new"]))

    def __repr__(self) -> str:
        parent = self.__name__.rsplit(".", 1)[0]
        return (f"<function {parent}.{self.__dict__['_function'].__name__} (also the deprecated "
                f"module name of {self.__dict__['_new']})>")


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
        _warn(old, self.new)
        # The import system returns what sys.modules holds after exec_module: the new module
        # itself, so that old and new spellings share one module and one set of classes.
        sys.modules[old] = importlib.import_module(self.new)


class _Finder(importlib.abc.MetaPathFinder):
    """Answers imports of the old dotted names (see the module docstring)."""

    def find_spec(self, fullname: str, path=None, target=None):
        if fullname in MODULES:
            return importlib.machinery.ModuleSpec(fullname, _AliasLoader(*MODULES[fullname]))
        new = _new_name(fullname)
        if new is None:
            return None
        return importlib.machinery.ModuleSpec(fullname, _Loader(new))


class _AliasLoader(importlib.abc.Loader):
    def __init__(self, new: str, function: str) -> None:
        self.new, self.function = new, function

    def create_module(self, spec):  # noqa: D102
        return None

    def exec_module(self, module: types.ModuleType) -> None:
        old = module.__spec__.name  # type: ignore[union-attr]
        _warn(old, self.new)
        mod, name = self.function.split(":")
        fn = getattr(importlib.import_module(mod), name)
        sys.modules[old] = CallableModule(old, self.new, fn)


def install(package: types.ModuleType) -> None:
    """Register the finder and the callable ``luxel.bake`` / ``luxel.render`` modules (once)."""
    if not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.insert(0, _Finder())
    for old, new in PACKAGES.items():
        name = old.rsplit(".", 1)[1]
        alias = CallableModule(old, new, getattr(package, name))
        sys.modules[old] = alias
        setattr(package, name, alias)
