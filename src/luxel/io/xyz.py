"""XYZ and extended XYZ (multi-frame) reader.

Plain XYZ: per frame a count line, a comment line, then ``El x y z [extra ...]`` lines.
Extended XYZ: the comment line holds ``key=value`` pairs, among them
``Lattice="ax ay az bx by bz cx cy cz"`` and ``Properties=name:T:n:...`` (T one of S string,
R real, I integer, L logical; n columns) naming the columns.

One fast scan indexes the byte offset of every frame (the count line says how many lines to
skip, and the skip is a NumPy newline search), and a frame is parsed only when asked for.
"""

from __future__ import annotations

import mmap
import re
from pathlib import Path

import numpy as np

from ..errors import ReadError
from ..scene import Frame, Scene
from ._registry import (Format, lazy_scene, RadiiMap, RadiusPolicy, decode, is_number, line_offsets_after,
                        make_frame, names_to_types, parse_rows, read_bytes, register)

_KV = re.compile(r"""([A-Za-z_][\w\-]*)\s*=\s*("(?:[^"\\]|\\.)*"|'[^']*'|\{[^}]*\}|\S+)""")
_SPECIES = ("species", "element", "symbol", "type", "types")
_POS = ("pos", "positions", "position")
_VEL = ("velo", "vel", "velocity", "velocities")


def parse_comment(comment: str) -> dict[str, str]:
    """Extended-XYZ ``key=value`` pairs of a comment line (keys lower-cased, quotes removed)."""
    out = {}
    for m in _KV.finditer(comment):
        v = m.group(2)
        if v[:1] in "\"'{" and len(v) >= 2:
            v = v[1:-1]
        out[m.group(1).lower()] = v
    return out


def _properties(path: Path, spec: str, line: int, frame: int) -> list[tuple[str, str, int]]:
    parts = spec.split(":")
    if len(parts) % 3:
        raise ReadError(path, f"Properties={spec!r} is not name:type:count triples", frame=frame, line=line)
    props = []
    for i in range(0, len(parts), 3):
        name, typ, cnt = parts[i], parts[i + 1].upper(), parts[i + 2]
        if typ not in ("S", "R", "I", "L") or not cnt.isdigit() or int(cnt) < 1:
            raise ReadError(path, f"bad Properties entry {':'.join(parts[i:i + 3])!r}", frame=frame, line=line)
        props.append((name, typ, int(cnt)))
    return props


def _index(path: Path) -> tuple[list[tuple[int, int, int, int]], ReadError | None]:
    """Frames as (start byte, stop byte, first line, atom count), and the error that ended the scan."""
    size = path.stat().st_size
    if size == 0:
        raise ReadError(path, "empty file")
    frames: list[tuple[int, int, int, int]] = []
    bad = None
    with open(path, "rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
        buf = np.frombuffer(mm, dtype=np.uint8)
        try:
            pos, line = 0, 1
            while pos < size:
                eol = mm.find(b"\n", pos)
                head = mm[pos:size if eol < 0 else eol].strip()
                k = len(frames)
                if not head:
                    if not mm[pos:].strip():
                        break  # trailing blank lines
                    bad = ReadError(path, f"blank line where the atom count of frame {k} was expected",
                                    frame=k, line=line)
                    break
                try:
                    n = int(head)
                except ValueError:
                    bad = ReadError(path, f"expected the atom count of frame {k}, found {head[:40]!r}"
                                    f"{' (not an XYZ file?)' if k == 0 else ''}", frame=k, line=line)
                    break
                if n < 0:
                    bad = ReadError(path, f"negative atom count {n}", frame=k, line=line)
                    break
                stop = line_offsets_after(buf, pos, n + 2)
                frames.append((pos, size if stop is None else stop, line, n))
                if stop is None:
                    break  # last frame; the parser checks whether it is complete
                pos, line = stop, line + n + 2
        finally:
            del buf  # release the view so the mmap can close
    if not frames:
        raise bad if bad is not None else ReadError(path, "empty file (only blank lines)")
    return frames, bad


def read_xyz(path: Path, *, radius: float | None = None, radii: RadiiMap = None) -> Scene:
    """Read an XYZ / extended XYZ file as a lazy scene (see the module docstring)."""
    frames, bad = _index(path)
    policy = RadiusPolicy(path, radius, radii)

    def load(k: int) -> Frame:
        if k == len(frames) and bad is not None:
            raise bad
        start, stop, line, n = frames[k]
        return _parse_frame(path, decode(path, read_bytes(path, start, stop), line, k), k, line, n, policy)

    return lazy_scene(path, len(frames) + (bad is not None), load, {"format": "xyz"})


def _parse_frame(path: Path, text: str, k: int, line: int, n: int, policy: RadiusPolicy) -> Frame:
    parts = text.split("\n", 2)
    if len(parts) < 2:
        raise ReadError(path, "file ends after the atom count (no comment line)", frame=k, line=line)
    comment = parts[1].rstrip("\r")
    body = parts[2] if len(parts) > 2 else ""
    if body.strip() == "":
        if n == 0:
            raise ReadError(path, "frame has no atoms", frame=k, line=line)
        raise ReadError(path, f"file ends early: expected {n} atom lines, found 0", frame=k, line=line + 2)
    body = body.rstrip() + "\n"  # the last frame may end in blank lines
    kv = parse_comment(comment) if "=" in comment else {}
    if "properties" in kv or "lattice" in kv:
        props = _properties(path, kv.get("properties", "species:S:1:pos:R:3"), line + 1, k)
    else:
        first = body.split("\n", 1)[0].split()
        if len(first) < 4:
            raise ReadError(path, f"expected 'element x y z', found {len(first)} columns", frame=k, line=line + 2)
        props = [("species", "S", 1), ("pos", "R", 3)] + [(f"column_{c + 1}", "S" if not is_number(t) else "R", 1)
                                                         for c, t in enumerate(first[4:], start=4)]
    ncols = sum(c for _, _, c in props)
    str_cols, col = [], 0
    for _, typ, cnt in props:
        if typ in ("S", "L"):
            str_cols += range(col, col + cnt)
        col += cnt
    data, labels = parse_rows(path, body, nrows=n, ncols=ncols, first_line=line + 2, frame=k, str_cols=str_cols)

    positions = file_radii = types = None
    names: tuple[str, ...] = ()
    attributes: dict[str, np.ndarray] = {}
    col = 0
    for name, typ, cnt in props:
        block = data[:, col:col + cnt]
        low = name.lower()
        if typ == "S":
            if types is None and cnt == 1 and (low in _SPECIES or positions is None):
                codes = block[:, 0].astype(np.intp)
                types, names = names_to_types(np.asarray(labels[col], dtype=object)[codes].astype(str))
        elif typ == "L":
            true = np.array([s.upper() in ("T", "TRUE", "1") for s in labels.get(col, [])] or [False])
            attributes[name] = true[block.astype(np.intp)].squeeze(axis=1) if cnt == 1 else true[block.astype(np.intp)]
        elif low in _POS and cnt == 3 and positions is None:
            positions = block
        elif low in ("radius", "radii") and cnt == 1:
            file_radii = block[:, 0]
        elif low in ("diameter", "diameters") and cnt == 1:
            file_radii = block[:, 0] / 2
        else:
            value = block[:, 0] if cnt == 1 else block
            if typ == "I":
                if not np.all(value == np.round(value)):
                    raise ReadError(path, f"property {name!r} is declared integer (I) but has fractions",
                                    frame=k, line=line + 1)
                value = value.astype(np.int64)
            attributes["velocity" if low in _VEL and cnt == 3 else name] = value
        col += cnt
    if positions is None:
        raise ReadError(path, "Properties has no pos:R:3 column", frame=k, line=line + 1)
    if not names:
        names = ("1",)
    box = None
    if "lattice" in kv:
        lat = kv["lattice"].split()
        if len(lat) != 9 or not all(is_number(t) for t in lat):
            raise ReadError(path, f"Lattice must be 9 numbers, got {kv['lattice'][:60]!r}", frame=k, line=line + 1)
        m = np.array(lat, dtype=np.float64).reshape(3, 3)
        if np.all(m[~np.eye(3, dtype=bool)] == 0):  # only an orthogonal cell is a box
            origin = np.zeros(3)
            o = kv.get("origin", "").split()
            if len(o) == 3 and all(is_number(t) for t in o):
                origin = np.array(o, dtype=np.float64)
            box = np.stack([origin, origin + np.diag(m)])
    r = policy.resolve(n, file_radii, types, names, frame=k)
    return make_frame(path, k, positions=positions, radii=r, types=types, type_names=names,
                      attributes=attributes, box=box)


def sniff(head: bytes) -> bool:
    """An atom count line, a comment line, then a line starting ``label x y z``."""
    lines = head.split(b"\n", 3)
    if len(lines) < 3 or not lines[0].strip().isdigit():
        return False
    fields = lines[2].split()
    if b"properties=" in lines[1].lower() or b"lattice=" in lines[1].lower():
        return True
    return len(fields) >= 4 and all(is_number(f.decode("ascii", "replace")) for f in fields[1:4])


register(Format("xyz", (".xyz", ".extxyz"), read_xyz, sniff, (), "XYZ and extended XYZ"))
