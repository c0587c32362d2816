"""Helpers shared by the subcommands: parsing of option values, frame ranges, progress bars.

Nothing here imports numpy or numba at module level, so that ``luxel --help`` stays fast.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path


class UsageError(Exception):
    """A command-line value that cannot be parsed or options that do not fit together
    (exit status 2)."""


def floats(text: str, n: int, what: str) -> tuple[float, ...]:
    """'1,2,3' -> (1.0, 2.0, 3.0); exactly ``n`` numbers or a UsageError naming ``what``."""
    try:
        vals = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise UsageError(f"{what} must be {n} comma-separated numbers, got {text!r}") from None
    if len(vals) != n:
        raise UsageError(f"{what} must be {n} comma-separated numbers, got {text!r}")
    return vals


def size(text: str) -> tuple[int, int]:
    """'1024x768' -> (1024, 768) (width, height in pixels)."""
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise UsageError(f"--size must look like 1024x768, got {text!r}") from None
    if w < 1 or h < 1:
        raise UsageError(f"--size must be positive, got {text!r}")
    return w, h


def frame_range(text: str | None, n: int, source: str = "the file") -> list[int]:
    """'K', 'A:B' or 'A:B:S' -> frame indices of data with ``n`` frames (default: [0]).

    Python slice semantics, negative indices from the end, except that an explicit stop
    beyond the data is an error rather than silently shortened: ``--frames 0:100`` on 40
    frames is almost always a mistake, and a movie 60 frames short is an expensive way to
    find out. ``source`` names the data in the messages ("FILE", "the store ...").
    """
    if text is None:
        return [0]
    try:
        if ":" in text:
            parts = [int(p) if p.strip() else None for p in text.split(":")]
            if len(parts) > 3:
                raise ValueError
            if len(parts) == 3 and parts[2] == 0:
                raise UsageError(f"--frames {text}: the step must not be 0")
            stop = parts[1]
            if stop is not None and stop > n:
                raise UsageError(f"--frames {text} goes beyond the data: {source} has {n} "
                                 f"frame(s) (0..{n - 1})")
            return list(range(n))[slice(*parts)]
        k = int(text)
    except ValueError:
        raise UsageError(f"--frames must be K or A:B[:STEP], got {text!r}") from None
    if not -n <= k < n:
        raise UsageError(f"frame {k} is out of range: {source} has {n} frame(s)")
    return [k % n]


#: How the library's parameters are spelled on the command line. Library messages name
#: parameters as Python does (``force=True``, ``estimator='path'``, ``samples=40``, or a bare
#: ``prepass_samples``); :func:`in_flags` rewrites them, in this one place.
PARAMETER_FLAGS = {"force": "--force", "samples": "--samples", "estimator": "--estimator",
                   "prepass_samples": "--prepass-samples", "resolution": "--res", "res": "--res",
                   "seed": "--seed", "sampler": "--sampler", "parametrization": "--parametrization",
                   "dtype": "--dtype", "chunk_size": "--chunk-size", "bounces": "--bounces",
                   "albedo": "--albedo", "max_distance": "--max-distance",
                   "ao_estimator": "--ao-estimator"}
#: Parameters named without a value (``leave prepass_samples out``): only those whose name
#: cannot be a plain word of the message.
_BARE = ("prepass_samples", "max_distance", "chunk_size", "ao_estimator")
_NAMED = re.compile(r"(?<![\w-])(" + "|".join(sorted(PARAMETER_FLAGS, key=len, reverse=True))
                    + r")=(True|'[^']*'|[^\s;,)]+|(?=[\s;,)]|$))")
_BARE_RE = re.compile(r"(?<![\w=-])(" + "|".join(_BARE) + r")(?![\w=])")


def in_flags(message: str) -> str:
    """A library message with its parameters spelled as command-line flags:
    ``force=True`` -> ``--force``, ``estimator='path'`` -> ``--estimator path``,
    ``samples=32`` -> ``--samples 32``, ``samples=`` -> ``--samples``, ``prepass_samples``
    -> ``--prepass-samples``."""
    def named(m: re.Match) -> str:
        flag, value = PARAMETER_FLAGS[m.group(1)], m.group(2)
        if value == "True" and m.group(1) == "force":
            return flag
        return f"{flag} {value.strip(chr(39))}" if value else flag

    message = message.replace("pass force=True", "use --force")
    return _BARE_RE.sub(lambda m: PARAMETER_FLAGS[m.group(1)], _NAMED.sub(named, message))


def is_store(path: str | Path) -> bool:
    """Whether ``path`` is a luxel/Zarr store directory (rather than a particle file)."""
    p = Path(path)
    return p.is_dir() and (p / "zarr.json").exists()


def read_options(p: argparse.ArgumentParser) -> None:
    """Options of commands that read particle files (``--format``, ``--radius``,
    ``--topology``); :func:`read_kwargs` turns them into ``luxel.io.read`` keywords."""
    p.add_argument("--format", default=None, help="file format (default: from suffix and content)")
    p.add_argument("--radius", type=float, default=None,
                   help="radius for files without radii (default 1.0, with a warning)")
    p.add_argument("--topology", default=None, metavar="TOP",
                   help="topology file for a trajectory without one (XTC, TRR, DCD, NetCDF): "
                        "GRO, PDB, TPR, PSF, PRMTOP, ...")


def read_kwargs(args: argparse.Namespace) -> dict:
    """``luxel.io.read`` keywords from the options of :func:`read_options` (those given)."""
    out: dict = {"format": getattr(args, "format", None), "radius": getattr(args, "radius", None)}
    if getattr(args, "topology", None) is not None:
        out["topology"] = args.topology
    return out


def cluster_options(p: argparse.ArgumentParser) -> None:
    """``--cluster local:N`` / ``--scheduler tcp://HOST:PORT``: run on a Dask cluster."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--cluster", default=None, metavar="local:N",
                   help="run on a Dask LocalCluster of N worker processes on this machine "
                        "(bound to 127.0.0.1); needs luxel[cluster]")
    g.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run on the workers of an existing Dask scheduler (input and store on "
                        "a filesystem they share; docs/cluster.md)")


def cluster_of(args: argparse.Namespace) -> str | None:
    """The cluster spec of :func:`cluster_options` (None: run here). ``--cluster`` takes
    only local:N; ``--scheduler`` only an address. With a cluster, Dask's own INFO lines
    (scheduler start, workers registering, ...) are kept off the terminal unless -v."""
    if args.cluster is not None or args.scheduler is not None:
        import logging

        try:  # first: importing it configures its loggers (at INFO)
            import distributed  # noqa: F401
        except ImportError:
            pass  # connect() says what to install
        want = logging.INFO if getattr(args, "verbose", False) else \
            (logging.ERROR if getattr(args, "quiet", False) else logging.WARNING)
        logging.getLogger("distributed").setLevel(want)
    if args.cluster is not None:
        if not args.cluster.startswith("local:"):
            raise UsageError(f"--cluster takes local:N, got {args.cluster!r} (an existing "
                             "scheduler: --scheduler tcp://HOST:PORT)")
        return args.cluster
    if args.scheduler is not None:
        if "://" not in args.scheduler:
            raise UsageError(f"--scheduler takes an address such as tcp://HOST:PORT, got "
                             f"{args.scheduler!r}")
        return args.scheduler
    return None


def model_options(p: argparse.ArgumentParser, defaults: bool) -> None:
    """The shading-model options shared by ``bake`` and the reference shadings of ``render``.

    With ``defaults=False`` every option defaults to None, so a command can tell whether it
    was given (and refuse options that do not apply to the chosen shading).
    """
    d = (lambda v: v) if defaults else (lambda v: None)
    p.add_argument("--bounces", type=int, default=d(3), help="di: diffuse bounces (default 3)")
    p.add_argument("--albedo", type=float, default=d(0.8),
                   help="di: particle reflectance (default 0.8)")
    p.add_argument("--sky", type=float, default=d(1.0), help="di: sky radiance (default 1)")
    p.add_argument("--sun", default=None, metavar="X,Y,Z:E",
                   help="di: a directional light towards X,Y,Z with irradiance E "
                        "(default E = pi, what the whole sky gives)")
    p.add_argument("--max-distance", type=float, default=None,
                   help="ao: ignore occluders farther than this (world units)")


def model_from_args(kind: str, args: argparse.Namespace):
    """``luxel.AmbientOcclusion`` (kind "ao") or ``DiffuseInterreflection`` ("di") from the
    options of :func:`model_options`; options of the other model are a UsageError."""
    import math

    from ..baking import AmbientOcclusion, DiffuseInterreflection, Sun

    flag = "--model" if getattr(args, "command", "") == "bake" else "--shading"
    if kind == "ao":
        if args.sun:
            raise UsageError(f"--sun needs {flag} {'di' if flag == '--model' else 'reference-di'}")
        return AmbientOcclusion(args.max_distance)
    if args.max_distance is not None:
        raise UsageError(f"--max-distance applies to {flag} "
                         f"{'ao' if flag == '--model' else 'reference-ao'}")
    sun = None
    if args.sun:
        d, _, e = args.sun.partition(":")
        sun = Sun(floats(d, 3, "--sun direction"),
                  float(floats(e, 1, "--sun irradiance")[0]) if e else math.pi)
    return DiffuseInterreflection(3 if args.bounces is None else args.bounces,
                                  0.8 if args.albedo is None else args.albedo,
                                  1.0 if args.sky is None else args.sky, sun)


def progress(total: int, desc: str, quiet: bool, unit: str = "frame"):
    """A tqdm bar on stderr (disabled with -q or for a single item)."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, disable=quiet or total <= 1,
                file=sys.stderr, dynamic_ncols=True)


def interrupted(exc: BaseException) -> bool:
    """Is ``exc`` a Ctrl-C? Also when numba turned it into a SystemError: a signal that
    lands while a parallel kernel is being entered surfaces as "SystemError: ... returned a
    result with an exception set", with the KeyboardInterrupt as its direct cause (only
    ``__cause__`` is followed: an error raised while handling a Ctrl-C is still an error)."""
    seen = 0
    e: BaseException | None = exc
    while e is not None and seen < 16:
        if isinstance(e, KeyboardInterrupt):
            return True
        e = e.__cause__
        seen += 1
    return False
