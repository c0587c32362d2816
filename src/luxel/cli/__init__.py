"""The ``luxel`` command: thin subcommands over the public API (no logic of their own).

Each subcommand is a module of this package exposing ``add_parser(sub, common) -> None``
(adds its parser to the ``sub`` subparsers, with ``common`` as a parent) and
``run(args) -> int`` (the exit status); :data:`COMMANDS` lists them in ``--help`` order.
``view`` is registered when its module ``luxel.cli.view`` exists.

Every subcommand takes ``--threads N`` and ``-q/-v``. Errors print one line
(``luxel: error: ...``) and exit with status 1 (2 for bad usage, 130 when interrupted);
``-v`` also prints the traceback.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
import traceback
from collections.abc import Sequence
from types import ModuleType

from ._util import UsageError, interrupted

__all__ = ["COMMANDS", "OPTIONAL_COMMANDS", "UsageError", "main"]

#: Subcommand modules of this package, in the order ``luxel --help`` lists them.
COMMANDS: tuple[str, ...] = ("info", "render", "bake", "compress", "diff", "demo", "study")
#: Subcommands registered only when their module exists (written elsewhere, may be absent).
OPTIONAL_COMMANDS: tuple[str, ...] = ("view",)

log = logging.getLogger("luxel")


def _modules() -> dict[str, ModuleType]:
    mods = {name: importlib.import_module(f"{__name__}.{name}") for name in COMMANDS}
    for name in OPTIONAL_COMMANDS:
        try:
            mods[name] = importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as exc:
            # Only the module's own absence makes the command optional; a missing
            # dependency *inside* it is a real error and must not hide the command silently.
            if exc.name != f"{__name__}.{name}":
                raise
    return mods


def common_options() -> argparse.ArgumentParser:
    """The parent parser of every subcommand: ``--threads``, ``-q``, ``-v``."""
    p = argparse.ArgumentParser(add_help=False)
    g = p.add_argument_group("common options")
    g.add_argument("--threads", type=int, default=None, metavar="N",
                   help="threads for the parallel kernels (default: all cores)")
    g.add_argument("-q", "--quiet", action="store_true", help="only errors; no progress bars")
    g.add_argument("-v", "--verbose", action="store_true", help="more messages; tracebacks on errors")
    return p


def parser(modules: dict[str, ModuleType] | None = None) -> argparse.ArgumentParser:
    """The ``luxel`` argument parser with every available subcommand."""
    modules = _modules() if modules is None else modules
    common = common_options()
    top = argparse.ArgumentParser(
        prog="luxel", description="Global illumination for interactive particle visualization.")
    top.add_argument("--version", action="version", version=_version())
    sub = top.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for mod in modules.values():
        mod.add_parser(sub, common)
    return top


def _version() -> str:
    from .. import __version__

    return f"luxel {__version__}"


def _setup(args: argparse.Namespace) -> None:
    level = logging.ERROR if args.quiet else (logging.INFO if args.verbose else logging.WARNING)
    logging.basicConfig(level=level, format="luxel: %(message)s", stream=sys.stderr)
    from ..config import set_threads

    set_threads(args.threads)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``luxel`` console script; returns the exit status."""
    modules = _modules()
    top = parser(modules)
    args = top.parse_args(argv)
    from ..errors import LuxelError

    try:
        _setup(args)
        return modules[args.command].run(args)
    except UsageError as exc:
        top.exit(2, f"luxel {args.command}: error: {exc}\n")
    except (LuxelError, OSError) as exc:
        if args.verbose:
            traceback.print_exc()
        msg = str(exc) if isinstance(exc, LuxelError) else \
            f"{exc.strerror or exc}: {exc.filename or ''}".rstrip(": ")
        print(f"luxel: error: {msg}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("luxel: interrupted", file=sys.stderr)
        return 130
    except SystemError as exc:
        if not interrupted(exc):
            raise
        print("luxel: interrupted", file=sys.stderr)
        return 130
    return 0
