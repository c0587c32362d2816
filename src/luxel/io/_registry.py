"""The reader registry and the helpers shared by every reader.

A reader is a function ``read(path, *, radius, radii, **options) -> Scene`` registered under
a format name with its suffixes and a ``sniff(head) -> bool`` test on the first bytes of the
file. :func:`read` picks a reader by content first (a sniff that matches is more reliable than
a suffix: ``.dat`` and ``.txt`` mean nothing) and by suffix second.

The helpers turn parsed columns into a validated :class:`~luxel.scene.Frame`: radii by the
radius rules, type names, vector attributes, and errors that name the file, line and frame.
"""

from __future__ import annotations

import io
import logging
import os
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import LuxelError, ReadError, SceneError
from ..scene import Frame, Scene

log = logging.getLogger("luxel.io")

Reader = Callable[..., Scene]
RadiiMap = Mapping[str | int, float] | None

#: Bytes handed to each sniffer.
HEAD_BYTES = 4096


@dataclass(frozen=True)
class Format:
    """One registered file format."""

    name: str
    suffixes: tuple[str, ...]
    reader: Reader
    sniff: Callable[[bytes], bool]
    options: tuple[str, ...] = ()
    description: str = ""
    gzip: bool = False  # the reader also reads gzip-compressed files (FILE.gz)


_FORMATS: dict[str, Format] = {}


def register(fmt: Format) -> Format:
    """Add ``fmt`` to the registry (replacing a format of the same name)."""
    _FORMATS[fmt.name] = fmt
    return fmt


def formats() -> dict[str, tuple[str, ...]]:
    """Registered format names and the suffixes each is chosen by, e.g. ``{"xyz": (".xyz", ".extxyz"), ...}``
    (an entry without a dot is the start of a file name: ``"POSCAR"``)."""
    return {f.name: f.suffixes for f in _FORMATS.values()}


def _supported() -> str:
    return ", ".join(f"{f.name} ({' '.join(f.suffixes)})" for f in _FORMATS.values())


def _head(path: Path) -> bytes:
    try:
        with open(path, "rb") as fh:
            return fh.read(HEAD_BYTES)
    except FileNotFoundError:
        raise ReadError(path, "no such file") from None
    except IsADirectoryError:
        raise ReadError(path, "is a directory, not a file") from None
    except OSError as exc:
        raise ReadError(path, f"cannot open: {exc.strerror or exc}") from None


def _gunzip_head(path: Path) -> bytes:
    import gzip
    import zlib

    try:
        with gzip.open(path, "rb") as fh:
            return fh.read(HEAD_BYTES)
    except (OSError, EOFError, zlib.error):
        return b""


def _sniffs(f: Format, head: bytes) -> bool:
    try:
        return bool(f.sniff(head))
    except Exception:
        return False


def read_maybe_gzip(path: Path) -> bytes:
    """The bytes of ``path``, decompressed if it is gzip; a bad archive is a ReadError."""
    import gzip
    import zlib

    with open(path, "rb") as fh:
        raw = fh.read()
    if raw[:2] != b"\x1f\x8b":
        return raw
    try:
        return gzip.decompress(raw)
    except (OSError, EOFError, zlib.error) as exc:
        raise ReadError(path, f"corrupt gzip file: {exc}") from None


def detect(path: str | os.PathLike[str]) -> str:
    """Name of the format of ``path``: by content where a sniffer recognizes it, else by suffix.

    Raises ReadError for a missing file or an unrecognized format.
    """
    p = Path(path)
    head = _head(p)
    if head[:2] == b"\x1f\x8b":  # gzip: formats whose readers read it, by content or inner suffix
        inner = _gunzip_head(p)
        for f in _FORMATS.values():
            if f.gzip and (_sniffs(f, inner) or Path(p.stem).suffix.lower() in f.suffixes):
                return f.name
    for f in _FORMATS.values():
        try:
            if f.sniff(head):
                return f.name
        except Exception:  # a sniffer must never decide the outcome by crashing
            continue
    suffix = p.suffix.lower()
    for f in _FORMATS.values():
        if suffix in f.suffixes:
            return f.name
    for f in _FORMATS.values():  # file names without a suffix: POSCAR, XDATCAR_300K, ...
        if any(not s.startswith(".") and p.name.upper().startswith(s) for s in f.suffixes):
            return f.name
    what = "empty file" if not head else "unrecognized file format"
    raise ReadError(p, f"{what}; supported formats: {_supported()} (or pass format=)")


def read(
    path: str | os.PathLike[str],
    format: str | None = None,
    *,
    radius: float | None = None,
    radii: RadiiMap = None,
    **options: Any,
) -> Scene:
    """Read a particle file into a :class:`~luxel.scene.Scene` (frames loaded on demand).

    Parameters
    ----------
    path : path-like
        The file.
    format : str, optional
        Force a format (see :func:`formats`); default: sniffed from content, else by suffix.
    radius : float, optional
        Radius (world units) of every particle when the file has no radii and ``radii`` does
        not apply.
    radii : mapping of type name (str) or type index (int) to float, optional
        Radius by particle type when the file has no radii. A str key matches a type name;
        an int key matches the type named ``str(key)`` (LAMMPS types are named "1", "2", ...)
        and otherwise the 0-based type index.
    **options
        Format-specific options (see docs/io.md), e.g. ``atom_style="full"`` for LAMMPS data
        files, ``positions="/particles/pos"`` for HDF5, ``topology="conf.gro"`` for an XTC,
        TRR, DCD or NetCDF trajectory (read through MDAnalysis).

    Raises
    ------
    luxel.errors.ReadError
        Missing file, unknown format, or malformed content (naming file, line or frame).
    """
    p = Path(path)
    if format is None:
        name = detect(p)
    else:
        name = str(format).lower()
        if name not in _FORMATS:
            raise ReadError(p, f"unknown format {format!r}; supported formats: {_supported()}")
        _head(p)  # "no such file" before any format-specific message
    fmt = _FORMATS[name]
    unknown = sorted(set(options) - set(fmt.options))
    if unknown:
        known = ", ".join(("radius", "radii") + fmt.options)
        raise ReadError(p, f"unknown option(s) {', '.join(unknown)} for format {name!r} (known: {known})")
    if radius is not None:
        try:
            ok = float(radius) > 0 and np.isfinite(float(radius))
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ReadError(p, f"radius= must be a positive number, got {radius!r}")
    try:
        with np.errstate(under="ignore"):  # tiny numbers are fine; callers may run with seterr(all="raise")
            return fmt.reader(p, radius=radius, radii=radii, **options)
    except LuxelError:
        raise
    except FloatingPointError as exc:
        raise ReadError(p, f"numbers out of range: {exc}") from None
    except (OSError, MemoryError) as exc:
        raise ReadError(p, f"cannot read: {exc}") from exc


def lazy_scene(path: Path, n: int, load: Callable[[int], Frame], metadata: Mapping[str, Any]) -> Scene:
    """``Scene.lazy`` over ``load``, with floating-point trouble turned into a ReadError for that frame."""

    def guarded(k: int) -> Frame:
        try:
            with np.errstate(under="ignore"):
                return load(k)
        except FloatingPointError as exc:
            raise ReadError(path, f"numbers out of range: {exc}", frame=k) from None
        except (OSError, MemoryError) as exc:
            raise ReadError(path, f"cannot read: {exc}", frame=k) from exc

    return Scene.lazy(n, guarded, source=str(path), metadata=metadata)


# ---------------------------------------------------------------------------------------
# Frames: radii rules, types, attributes, errors.
# ---------------------------------------------------------------------------------------


class RadiusPolicy:
    """The radius options of one read, and whether the "no radii" warning was given yet.

    Shared by all frames of a scene so that the warning is logged once per file, not per frame.
    """

    def __init__(self, path: Path, radius: float | None, radii: RadiiMap) -> None:
        self.path = path
        self.radius = None if radius is None else float(radius)
        if radii is not None and not isinstance(radii, Mapping):
            raise ReadError(path, f"radii= must be a mapping of type to radius, got {type(radii).__name__}")
        self.radii = radii
        self._warned = False

    def resolve(
        self,
        n: int,
        file_radii: np.ndarray | None,
        types: np.ndarray | None,
        type_names: Sequence[str],
        frame: int | None = None,
    ) -> np.ndarray | float:
        """Radii (N,) or a scalar: from the file, else by type, else ``radius``, else 1.0 (warned)."""
        if file_radii is not None:
            return file_radii
        if self.radii is not None:
            table = np.empty(len(type_names))
            for k, name in enumerate(type_names):
                table[k] = self._lookup(name, k, type_names, frame)
            t = np.zeros(n, dtype=np.intp) if types is None else types
            return table[t]
        if self.radius is not None:
            return self.radius
        if not self._warned:
            self._warned = True
            log.warning(
                "no radii in %s; using radius 1.0 for all particles (pass radius= or radii= to change)",
                self.path,
            )
        return 1.0

    def _lookup(self, name: str, index: int, type_names: Sequence[str], frame: int | None) -> float:
        assert self.radii is not None
        for key, value in self.radii.items():
            if str(key) == name:
                return float(value)
        for key, value in self.radii.items():
            # an int key is a type index only where no type is named like it
            if isinstance(key, (int, np.integer)) and int(key) == index and str(key) not in type_names:
                return float(value)
        raise ReadError(
            self.path,
            f"type {name!r} (index {index}) is missing from radii= (keys: {list(self.radii)})",
            frame=frame,
        )


def make_frame(path: Path, frame: int | None, **kwargs: Any) -> Frame:
    """``Frame(**kwargs)`` with ``where`` naming file and frame; SceneError becomes ReadError."""
    where = f"{path}, frame {frame}" if frame is not None else str(path)
    try:
        return Frame(where=where, **kwargs)
    except SceneError as exc:
        raise ReadError(path, f"invalid data: {exc}", frame=frame) from None


def lammps_types(path: Path, t: np.ndarray, *, frame: int | None = None, line: int | None = None,
                 ntypes: int = 0) -> tuple[np.ndarray, tuple[str, ...]]:
    """LAMMPS numeric types 1..M (float column) -> (0-based int32 indices, names "1".."M")."""
    if t.size and (not np.all(np.isfinite(t)) or np.any(t != np.round(t)) or t.min() < 1):
        bad = int(np.flatnonzero(~np.isfinite(t) | (t != np.round(t)) | (t < 1))[0])
        raise ReadError(path, f"atom type must be an integer >= 1, got {t[bad]!r} (atom {bad})",
                        frame=frame, line=line)
    m = max(int(t.max()) if t.size else 0, ntypes)
    return (t - 1).astype(np.int32), tuple(str(k + 1) for k in range(m))


def names_to_types(names: Sequence[str] | np.ndarray) -> tuple[np.ndarray, tuple[str, ...]]:
    """String labels (N,) -> (int32 indices, type names in order of first appearance)."""
    arr = np.asarray(names).astype(str)
    uniq, first, inv = np.unique(arr, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")  # first appearance, not alphabetical
    rank = np.empty(len(order), dtype=np.int32)
    rank[order] = np.arange(len(order), dtype=np.int32)
    return rank[inv.reshape(-1)], tuple(str(s) for s in uniq[order])


def int_types(t: np.ndarray) -> tuple[np.ndarray, tuple[str, ...]]:
    """Arbitrary integer labels -> (int32 indices into sorted labels, names str(label))."""
    uniq, inv = np.unique(np.asarray(t, dtype=np.int64), return_inverse=True)
    return inv.reshape(-1).astype(np.int32), tuple(str(int(u)) for u in uniq)


#: Vector attributes assembled from ``<prefix>x <prefix>y <prefix>z`` columns.
VECTOR_NAMES = {"v": "velocity", "vel": "velocity", "f": "force", "i": "image", "mu": "dipole",
                "omega": "angular_velocity", "angmom": "angular_momentum", "xu": "unwrapped",
                "xs": "scaled", "xsu": "scaled_unwrapped", "": "position"}
_INT_NAMES = {"id", "mol", "image", "type", "typeid", "proc", "procp1"}


def columns_to_attributes(names: Sequence[str], data: np.ndarray, skip: set[int]) -> dict[str, np.ndarray]:
    """Per-particle attributes from the columns of ``data`` (N, C) not in ``skip``.

    ``vx vy vz`` become ``"velocity"`` (N, 3) (also ``f*``, ``i*``, ``mu*``, ``omega*``,
    ``angmom*``); integral id/mol/image columns become int64.
    """
    out: dict[str, np.ndarray] = {}
    lower = [s.lower() for s in names]
    used = set(skip)
    for i, s in enumerate(lower):
        if i in used or not s.endswith("x"):
            continue
        prefix = s[:-1]
        if prefix + "y" in lower and prefix + "z" in lower:
            j, k = lower.index(prefix + "y"), lower.index(prefix + "z")
            if j in used or k in used:
                continue
            key = VECTOR_NAMES.get(prefix, VECTOR_NAMES.get(s[:-1] + "u", prefix.rstrip("_") or "vector"))
            if prefix in ("xu", "xs", "xsu"):
                key = VECTOR_NAMES[prefix]
            out[key] = _maybe_int(key, data[:, [i, j, k]])
            used |= {i, j, k}
    for i, s in enumerate(names):
        if i not in used:
            out[s] = _maybe_int(s.lower(), data[:, i])
    return out


def _maybe_int(name: str, col: np.ndarray) -> np.ndarray:
    if name in _INT_NAMES and np.all(np.isfinite(col)) and np.all(col == np.round(col)) \
            and (col.size == 0 or np.abs(col).max() < 2**62):
        return col.astype(np.int64)
    return col


# ---------------------------------------------------------------------------------------
# Text: decoding and fast number parsing with a slow path that finds the bad line.
# ---------------------------------------------------------------------------------------


def decode(path: Path, data: bytes, first_line: int = 1, frame: int | None = None) -> str:
    """UTF-8 text of ``data``; binary junk becomes a ReadError naming the line."""
    nul = data.find(b"\x00")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        at = exc.start if nul < 0 else min(nul, exc.start)
        raise ReadError(path, "binary data in a text file (not valid UTF-8)", frame=frame,
                        line=first_line + data.count(b"\n", 0, at)) from None
    if nul >= 0:
        raise ReadError(path, "binary data in a text file (NUL byte)", frame=frame,
                        line=first_line + data.count(b"\n", 0, nul))
    return text


_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*([eE][+-]?\d+)?|\.\d+([eE][+-]?\d+)?|inf|nan)$", re.I)


def is_number(s: str) -> bool:
    """True for a decimal number token (as LAMMPS and XYZ write them)."""
    return bool(_NUMBER.match(s))


def parse_rows(
    path: Path,
    text: str,
    *,
    nrows: int,
    ncols: int,
    first_line: int,
    frame: int | None = None,
    str_cols: Sequence[int] = (),
    delimiter: str | None = None,
    comments: str | None = None,
    what: str = "atom",
    skip_blank: bool = False,
) -> tuple[np.ndarray, dict[int, list[str]]]:
    """Parse ``nrows`` lines of ``ncols`` numbers into float64 (nrows, ncols).

    String columns (``str_cols``) are coded as 0, 1, ... into the returned lists of labels.
    The fast path is ``np.loadtxt``; when it fails, a line-by-line pass finds the first bad
    line for the message (1-based, counted from ``first_line``, the line of ``text[0]``).
    """
    labels: dict[int, list[str]] = {c: [] for c in str_cols}
    codes: dict[int, dict[str, int]] = {c: {} for c in str_cols}

    def coder(c: int) -> Callable[[str], float]:
        table, names = codes[c], labels[c]

        def code(s: str) -> float:
            k = table.get(s)
            if k is None:
                k = table[s] = len(names)
                names.append(s)
            return float(k)
        return code

    if nrows == 0:
        return np.zeros((0, ncols)), labels
    try:
        arr = np.loadtxt(io.StringIO(text), dtype=np.float64, delimiter=delimiter, comments=comments,
                         ndmin=2, converters={c: coder(c) for c in str_cols} or None,
                         quotechar=None, encoding=None)
        ok = arr.shape == (nrows, ncols)
    except (ValueError, TypeError, IndexError):
        ok = False
    if not ok:
        locate_bad_line(path, text, nrows=nrows, ncols=ncols, first_line=first_line, frame=frame,
                        str_cols=str_cols, delimiter=delimiter, comments=comments, what=what,
                        skip_blank=skip_blank)
    finite = np.isfinite(arr)
    if not finite.all():  # inf/nan would poison box conversions, radii and sorting downstream
        r, c = (int(v[0]) for v in np.nonzero(~finite))
        raise ReadError(path, f"column {c + 1} of {what} row {r + 1} is not a finite number ({arr[r, c]})",
                        frame=frame, line=_data_line(text, r, first_line, comments))
    return arr, labels


def _data_line(text: str, row: int, first_line: int, comments: str | None) -> int:
    """1-based line number of data row ``row`` (0-based) of ``text``, skipping what loadtxt skips."""
    seen = -1
    for i, raw in enumerate(text.split("\n")):
        body = raw.split(comments, 1)[0] if comments else raw
        if body.strip():
            seen += 1
            if seen == row:
                return first_line + i
    return first_line


def locate_bad_line(path: Path, text: str, *, nrows: int, ncols: int, first_line: int,
                    frame: int | None, str_cols: Sequence[int] = (), delimiter: str | None = None,
                    comments: str | None = None, what: str = "atom", skip_blank: bool = False) -> None:
    """Raise a ReadError for the first line of ``text`` that is not ``ncols`` numbers.

    Whole-line comments are skipped (as ``np.loadtxt`` does), blank lines only if ``skip_blank``.
    """
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    strs = set(str_cols)
    got = 0
    for i, raw in enumerate(lines):
        line = raw.split(comments, 1)[0] if comments else raw
        fields = line.split(delimiter) if delimiter else line.split()
        if delimiter:
            fields = [f.strip() for f in fields]
        lineno = first_line + i
        if comments and raw.lstrip().startswith(comments) or skip_blank and not raw.strip():
            continue
        if not fields or fields == [""]:
            raise ReadError(path, f"blank line where {what} line {got + 1} of {nrows} was expected",
                            frame=frame, line=lineno)
        if len(fields) != ncols:
            raise ReadError(path, f"expected {ncols} columns, found {len(fields)}", frame=frame, line=lineno)
        for c, tok in enumerate(fields):
            if c not in strs and not is_number(tok):
                raise ReadError(path, f"column {c + 1} is not a number: {tok[:40]!r}", frame=frame, line=lineno)
        got += 1
    if got < nrows:
        raise ReadError(path, f"file ends early: expected {nrows} {what} lines, found {got}",
                        frame=frame, line=first_line + len(lines))
    if got > nrows:
        raise ReadError(path, f"more {what} lines than the {nrows} the header claims",
                        frame=frame, line=first_line + nrows)
    raise ReadError(path, f"could not parse the {what} lines", frame=frame, line=first_line)


def line_offsets_after(buf: np.ndarray, start: int, count: int, chunk: int = 1 << 22) -> int | None:
    """Byte offset just past the ``count``-th newline at or after ``start``; None at end of file.

    A chunked NumPy scan, so skipping a million-line frame costs milliseconds.
    """
    pos = start
    n = len(buf)
    while count > 0 and pos < n:
        end = min(n, pos + chunk)
        nl = np.flatnonzero(buf[pos:end] == 10)
        if len(nl) >= count:
            return pos + int(nl[count - 1]) + 1
        count -= len(nl)
        pos = end
    if count == 0:
        return pos
    return None


def read_bytes(path: Path, start: int, stop: int) -> bytes:
    """Bytes ``[start, stop)`` of ``path`` (one frame of a lazily read text file)."""
    with open(path, "rb") as fh:
        fh.seek(start)
        return fh.read(stop - start)
