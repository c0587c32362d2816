"""LAMMPS text dump reader (``dump atom`` / ``dump custom``), multi-frame.

Each frame is ``ITEM: TIMESTEP``, ``ITEM: NUMBER OF ATOMS``, ``ITEM: BOX BOUNDS`` (orthogonal,
or triclinic ``xy xz yz`` with bounding-box lines) and ``ITEM: ATOMS <columns>``. Positions
come from ``x y z``, else unwrapped ``xu yu zu``, else scaled ``xs ys zs`` or ``xsu ysu zsu``
(converted with the box, tilt included). Particles are sorted by ``id`` since dumps are
unordered. One scan finds the byte offset of every ``ITEM: TIMESTEP``; a frame is parsed
only when asked for. ``scene.metadata["timesteps"]`` lists the timestep of every frame.
"""

from __future__ import annotations

import mmap
from pathlib import Path

import numpy as np

from ..errors import ReadError
from ..scene import Frame, Scene
from ._registry import (Format, lazy_scene, RadiiMap, RadiusPolicy, columns_to_attributes, decode, is_number,
                        lammps_types, make_frame, names_to_types, parse_rows, read_bytes, register)

_MARK = b"ITEM: TIMESTEP"
_COORDS = (("x", "y", "z"), ("xu", "yu", "zu"), ("xs", "ys", "zs"), ("xsu", "ysu", "zsu"))
_STRING_COLUMNS = {"element"}


def _index(path: Path) -> tuple[list[int], list[int], list[int | None]]:
    """Byte offset, first line and timestep (None if unreadable) of every frame."""
    size = path.stat().st_size
    if size == 0:
        raise ReadError(path, "empty file")
    with open(path, "rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
        lead = mm[:64].lstrip()
        if not lead.startswith(b"ITEM:"):
            raise ReadError(path, "not a LAMMPS dump: it does not start with 'ITEM: TIMESTEP'", line=1)
        offsets, steps = [], []
        pos = mm.find(_MARK)
        while pos >= 0:
            if pos == 0 or mm[pos - 1] == 10:  # only at the start of a line
                offsets.append(pos)
                eol = mm.find(b"\n", pos + len(_MARK))
                nxt = mm.find(b"\n", eol + 1) if eol >= 0 else -1
                tok = mm[eol + 1:nxt if nxt >= 0 else size].strip() if eol >= 0 else b""
                steps.append(int(tok) if tok.isdigit() else None)
            pos = mm.find(_MARK, pos + 1)
        if not offsets:
            raise ReadError(path, "no 'ITEM: TIMESTEP' line: not a LAMMPS dump", line=1)
        buf = np.frombuffer(mm, dtype=np.uint8)
        try:
            lines, first = [], 1 + int(np.count_nonzero(buf[:offsets[0]] == 10))
            for a, b in zip(offsets, offsets[1:] + [size]):
                lines.append(first)
                first += int(np.count_nonzero(buf[a:b] == 10))
        finally:
            del buf  # release the view so the mmap can close
    return offsets, lines, steps


def read_lammps_dump(path: Path, *, radius: float | None = None, radii: RadiiMap = None) -> Scene:
    """Read a LAMMPS text dump as a lazy scene (see the module docstring)."""
    offsets, lines, steps = _index(path)
    stops = offsets[1:] + [path.stat().st_size]
    policy = RadiusPolicy(path, radius, radii)

    def load(k: int) -> Frame:
        text = decode(path, read_bytes(path, offsets[k], stops[k]), lines[k], k)
        return _parse_frame(path, text, k, lines[k], policy)

    return lazy_scene(path, len(offsets), load, {"format": "lammps-dump", "timesteps": steps})


def _header(path: Path, text: str, k: int, line: int) -> tuple[dict[str, tuple[str, list[str], int]], str, int]:
    """Parse ITEM sections up to ATOMS: {item: (rest of ITEM line, value lines, line)}, atom text, its line."""
    items: dict[str, tuple[str, list[str], int]] = {}
    pos, ln = 0, line
    want = {"TIMESTEP": 1, "NUMBER OF ATOMS": 1, "BOX BOUNDS": 3}
    while True:
        eol = text.find("\n", pos)
        if eol < 0:
            raise ReadError(path, "file ends inside the frame header", frame=k, line=ln)
        head = text[pos:eol].strip()
        if not head.startswith("ITEM:"):
            raise ReadError(path, f"expected an 'ITEM:' line, found {head[:40]!r}", frame=k, line=ln)
        name = head[5:].strip()
        key = next((w for w in ("NUMBER OF ATOMS", "BOX BOUNDS", "TIMESTEP", "ATOMS") if name.startswith(w)), name)
        rest = name[len(key):].strip()
        pos, ln = eol + 1, ln + 1
        if key == "ATOMS":
            items[key] = (rest, [], ln - 1)
            return items, text[pos:], ln
        count = want.get(key, 1)  # UNITS, TIME: one value line
        vals = []
        for _ in range(count):
            eol = text.find("\n", pos)
            if eol < 0:
                if pos < len(text):
                    eol = len(text)
                else:
                    raise ReadError(path, f"file ends inside ITEM: {key}", frame=k, line=ln)
            vals.append(text[pos:eol])
            pos, ln = eol + 1, ln + 1
        items[key] = (rest, vals, ln - count)


def _parse_frame(path: Path, text: str, k: int, line: int, policy: RadiusPolicy) -> Frame:
    items, atoms, atoms_line = _header(path, text, k, line)
    for key in ("TIMESTEP", "NUMBER OF ATOMS", "BOX BOUNDS"):
        if key not in items:
            raise ReadError(path, f"frame has no 'ITEM: {key}' section", frame=k, line=line)
    _, [nline], nl = items["NUMBER OF ATOMS"]
    if not nline.strip().isdigit():
        raise ReadError(path, f"number of atoms is not an integer: {nline.strip()[:40]!r}", frame=k, line=nl)
    n = int(nline)
    lo, hi, tilt = _box(path, items["BOX BOUNDS"], k)
    names = items["ATOMS"][0].split()
    if not names:
        raise ReadError(path, "'ITEM: ATOMS' names no columns", frame=k, line=atoms_line - 1)
    if n == 0:
        raise ReadError(path, "frame has no atoms", frame=k, line=nl)
    cut = atoms.find("\nITEM:")  # ITEM: UNITS / TIME of the next frame precede its TIMESTEP
    block = atoms if cut < 0 else atoms[:cut + 1]
    block = block.rstrip() + "\n"
    str_cols = [i for i, s in enumerate(names) if s in _STRING_COLUMNS]
    data, labels = parse_rows(path, block, nrows=n, ncols=len(names), first_line=atoms_line,
                              frame=k, str_cols=str_cols)
    col = {s: i for i, s in enumerate(names)}
    if "id" in col:  # dumps are unordered: sort by id
        order = np.argsort(data[:, col["id"]], kind="stable")
        data = data[order]
    used: set[int] = set(str_cols)
    positions = None
    for trio in _COORDS:
        if all(c in col for c in trio):
            idx = [col[c] for c in trio]
            positions = data[:, idx]
            if trio[0].startswith("xs"):
                positions = _unscale(positions, lo, hi, tilt)
            used |= set(idx)
            break
    if positions is None:
        raise ReadError(path, f"no coordinate columns (x y z, xu yu zu, xs ys zs or xsu ysu zsu) in {names}",
                        frame=k, line=atoms_line - 1)
    file_radii = None
    if "radius" in col:
        file_radii, _ = data[:, col["radius"]], used.add(col["radius"])
    elif "diameter" in col:
        file_radii, _ = data[:, col["diameter"]] / 2, used.add(col["diameter"])
    types, tnames = None, ("1",)
    if "element" in col:
        codes = data[:, col["element"]].astype(np.intp)
        types, tnames = names_to_types(np.asarray(labels[col["element"]], dtype=object)[codes].astype(str))
    if "type" in col:
        t, tn = lammps_types(path, data[:, col["type"]], frame=k)
        if types is None:
            types, tnames = t, tn
        used.add(col["type"])
    attributes = columns_to_attributes(names, data, used)
    r = policy.resolve(n, file_radii, types, tnames, frame=k)
    return make_frame(path, k, positions=positions, radii=r, types=types, type_names=tnames,
                      attributes=attributes, box=np.stack([lo, hi]))


def _box(path: Path, item: tuple[str, list[str], int], k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lo, hi) bounding box and tilt (xy, xz, yz) from the BOX BOUNDS lines."""
    flags, vals, ln = item
    triclinic = flags.split()[:3] == ["xy", "xz", "yz"]
    rows = []
    for i, v in enumerate(vals):
        f = v.split()
        if len(f) != (3 if triclinic else 2) or not all(is_number(t) for t in f):
            raise ReadError(path, f"bad box bounds line {v.strip()[:60]!r}", frame=k, line=ln + i)
        rows.append([float(t) for t in f])
    b = np.array(rows)
    if not np.isfinite(b).all():
        raise ReadError(path, "box bounds are not finite", frame=k, line=ln)
    lo, hi = b[:, 0].copy(), b[:, 1].copy()
    tilt = b[:, 2] if triclinic else np.zeros(3)
    return lo, hi, tilt


def _unscale(s: np.ndarray, lo_b: np.ndarray, hi_b: np.ndarray, tilt: np.ndarray) -> np.ndarray:
    """Scaled (fractional) coordinates to world; for a triclinic box the bounds are of its bounding box."""
    xy, xz, yz = tilt
    lo, hi = lo_b.copy(), hi_b.copy()
    lo[0] -= min(0.0, xy, xz, xy + xz)
    hi[0] -= max(0.0, xy, xz, xy + xz)
    lo[1] -= min(0.0, yz)
    hi[1] -= max(0.0, yz)
    L = hi - lo
    x = lo[0] + s[:, 0] * L[0] + s[:, 1] * xy + s[:, 2] * xz
    y = lo[1] + s[:, 1] * L[1] + s[:, 2] * yz
    z = lo[2] + s[:, 2] * L[2]
    return np.stack([x, y, z], axis=1)


def sniff(head: bytes) -> bool:
    """A dump starts with an ``ITEM:`` line (TIMESTEP, or UNITS/TIME before it)."""
    return head.lstrip().startswith(b"ITEM: ") and b"ITEM: TIMESTEP" in head


register(Format("lammps-dump", (".lammpstrj", ".dump", ".lammpsdump"), read_lammps_dump, sniff, (),
                "LAMMPS text dump"))
