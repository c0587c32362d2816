"""CSV / TSV / whitespace-separated tables with a header line, one frame.

Lines starting with ``#`` (and blank lines) may precede the header. The header names the
columns: ``x y z`` (any case, or ``pos_x``/``position_x``/``px``) are required;
``radius``/``r``/``radii`` or ``diameter``/``d`` give radii; ``type``/``types``/``element``/
``species``/``typeid`` gives types (names, or integers named by their value); every other
numeric column becomes an attribute (``vx vy vz`` as ``"velocity"`` (N, 3)). The separator is
a comma when the header has one, a tab for ``.tsv`` or a tab-separated header, else whitespace.
Quoted CSV fields are not supported.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ReadError
from ..scene import Scene
from ._registry import (Format, RadiiMap, RadiusPolicy, columns_to_attributes, decode, int_types,
                        is_number, make_frame, names_to_types, parse_rows, register)

_AXES = {a: (a, f"pos_{a}", f"position_{a}", f"p{a}", f"pos{a}", f"{a}_pos") for a in "xyz"}
_RADIUS = ("radius", "r", "radii", "rad")
_DIAMETER = ("diameter", "d", "diam")
_TYPE = ("type", "types", "element", "species", "typeid", "type_id", "symbol")


def _find(lower: list[str], names: tuple[str, ...]) -> int | None:
    for name in names:
        if name in lower:
            return lower.index(name)
    return None


def read_table(path: Path, *, radius: float | None = None, radii: RadiiMap = None,
               delimiter: str | None = None) -> Scene:
    """Read a header-named table (see the module docstring); ``delimiter`` overrides the guess."""
    with open(path, "rb") as fh:
        raw = fh.read()
    text = decode(path, raw)
    if not text.strip():
        raise ReadError(path, "empty file")
    pos, line = 0, 1
    while True:  # skip comments and blank lines before the header
        eol = text.find("\n", pos)
        head = text[pos:eol if eol >= 0 else len(text)]
        if head.strip() and not head.lstrip().startswith("#"):
            break
        if eol < 0:
            raise ReadError(path, "no header line (only comments)", line=line)
        pos, line = eol + 1, line + 1
    body = text[eol + 1:] if eol >= 0 else ""
    if delimiter is None:
        delimiter = "," if "," in head else "\t" if ("\t" in head or path.suffix.lower() == ".tsv") else None
    names = [s.strip() for s in (head.split(delimiter) if delimiter else head.split())]
    lower = [s.lower() for s in names]
    if any(not s for s in names) or len(set(lower)) != len(lower):
        raise ReadError(path, f"header has empty or repeated column names: {names}", line=line)
    axes = [_find(lower, _AXES[a]) for a in "xyz"]
    if None in axes:
        raise ReadError(path, f"header needs x, y and z columns, found {names}", line=line)
    rows = [ln for ln in body.split("\n") if ln.strip()]
    # comment and blank lines are skipped by the parser; count rows the way it will
    nrows = sum(1 for ln in rows if not ln.lstrip().startswith("#"))
    if nrows == 0:
        raise ReadError(path, "table has a header but no rows", line=line + 1)
    first = next(ln for ln in rows if not ln.lstrip().startswith("#"))
    ti = _find(lower, _TYPE)
    fields = [f.strip() for f in (first.split(delimiter) if delimiter else first.split())]
    str_cols = [c for c, f in enumerate(fields[:len(names)]) if not is_number(f) and c == ti]
    data, labels = parse_rows(path, body, nrows=nrows, ncols=len(names), first_line=line + 1,
                              str_cols=str_cols, delimiter=delimiter, comments="#", what="data",
                              skip_blank=True)
    used = {c for c in axes if c is not None}
    types, tnames = None, ("1",)
    if ti is not None:
        used.add(ti)
        col = data[:, ti]
        if ti in str_cols:
            types, tnames = names_to_types(np.asarray(labels[ti], dtype=object)[col.astype(np.intp)].astype(str))
        elif np.all(col == np.round(col)):
            types, tnames = int_types(col)
        else:
            raise ReadError(path, f"column {names[ti]!r} holds fractional numbers, not types", line=line)
    ri, di = _find(lower, _RADIUS), _find(lower, _DIAMETER)
    file_radii = None
    if ri is not None:
        file_radii = data[:, ri]
        used.add(ri)
    elif di is not None:
        file_radii = data[:, di] / 2
        used.add(di)
    attributes = columns_to_attributes(names, data, used)
    r = RadiusPolicy(path, radius, radii).resolve(nrows, file_radii, types, tnames)
    frame = make_frame(path, None, positions=data[:, axes], radii=r, types=types, type_names=tnames,
                       attributes=attributes)
    return Scene([frame], source=str(path), metadata={"format": "table", "columns": names})


def sniff(head: bytes) -> bool:
    """The first line that is not a comment names columns including x, y and z."""
    for ln in head.split(b"\n"):
        s = ln.strip()
        if not s or s.startswith(b"#"):
            continue
        words = {w.strip().lower() for w in s.replace(b",", b" ").split()}
        return all(any(a.encode() in words for a in _AXES[ax]) for ax in "xyz")
    return False


register(Format("table", (".csv", ".tsv", ".txt", ".dat"), read_table, sniff, ("delimiter",),
                "CSV / whitespace table with a header"))
