"""LAMMPS data file reader (the ``read_data`` / ``write_data`` format), one frame.

The header gives counts (``N atoms``, ``M atom types``) and the box (``xlo xhi`` ...,
``xy xz yz``); sections follow, each a keyword line, a blank line and the rows. ``Atoms``
rows depend on the atom style, taken from the ``Atoms # style`` comment, else the
``atom_style=`` option, else inferred from the column count where that is unambiguous:

=========  ===============================  ====================
style      columns                          radius
=========  ===============================  ====================
atomic     id type x y z                    by type / option
charge     id type q x y z                  by type / option
molecular  id mol type x y z                by type / option
full       id mol type q x y z              by type / option
sphere     id type diameter density x y z   diameter / 2
=========  ===============================  ====================

Three trailing integer image flags per row are accepted (attribute ``"image"``). A
``Velocities`` section becomes attribute ``"velocity"``, ``Masses`` attribute ``"mass"``.
Atoms are sorted by id.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ReadError
from ..scene import Scene
from ._registry import (Format, RadiiMap, RadiusPolicy, decode, is_number, lammps_types,
                        make_frame, parse_rows, register)

STYLES: dict[str, tuple[str, ...]] = {
    "atomic": ("id", "type", "x", "y", "z"),
    "charge": ("id", "type", "q", "x", "y", "z"),
    "molecular": ("id", "mol", "type", "x", "y", "z"),
    "bond": ("id", "mol", "type", "x", "y", "z"),
    "angle": ("id", "mol", "type", "x", "y", "z"),
    "full": ("id", "mol", "type", "q", "x", "y", "z"),
    "sphere": ("id", "type", "diameter", "density", "x", "y", "z"),
    "dipole": ("id", "type", "q", "x", "y", "z", "mux", "muy", "muz"),
}
#: LAMMPS atom styles that exist but are not read (a clear error rather than a wrong guess).
_OTHER_STYLES = {"hybrid", "ellipsoid", "body", "line", "tri", "peri", "template", "electron", "dpd",
                 "edpd", "mdpd", "spin", "bpm/sphere", "wavepacket", "sph", "amoeba", "oxdna"}
SECTIONS = {
    "Atoms", "Velocities", "Masses", "Ellipsoids", "Lines", "Triangles", "Bodies", "Bonds", "Angles",
    "Dihedrals", "Impropers", "Pair Coeffs", "PairIJ Coeffs", "Bond Coeffs", "Angle Coeffs",
    "Dihedral Coeffs", "Improper Coeffs", "BondBond Coeffs", "BondAngle Coeffs",
    "MiddleBondTorsion Coeffs", "EndBondTorsion Coeffs", "AngleTorsion Coeffs",
    "AngleAngleTorsion Coeffs", "BondBond13 Coeffs", "AngleAngle Coeffs", "Atom Type Labels",
    "Bond Type Labels", "Angle Type Labels", "Dihedral Type Labels", "Improper Type Labels",
}


def read_lammps_data(path: Path, *, radius: float | None = None, radii: RadiiMap = None,
                     atom_style: str | None = None) -> Scene:
    """Read a LAMMPS data file (see the module docstring); ``atom_style`` overrides the comment."""
    with open(path, "rb") as fh:
        raw = fh.read()
    if not raw.strip():
        raise ReadError(path, "empty file")
    lines = decode(path, raw).split("\n")
    counts: dict[str, int] = {}
    bounds: dict[str, tuple[float, float]] = {}
    sections: dict[str, tuple[int, str]] = {}  # name -> (index of keyword line, comment)
    i = 1  # line 1 is a free comment
    while i < len(lines):
        body, _, comment = lines[i].partition("#")
        body = body.strip()
        if body in SECTIONS:
            sections[body] = (i, comment.strip())
        elif not sections and body:
            _header_line(path, body, i + 1, counts, bounds)
        i += 1
    if "atoms" not in counts:
        raise ReadError(path, "no 'N atoms' line in the header (not a LAMMPS data file?)", line=2)
    n = counts["atoms"]
    if n == 0 or "Atoms" not in sections:
        raise ReadError(path, "no atoms (no 'Atoms' section)" if n else "the header says 0 atoms")
    start, comment = sections["Atoms"]
    first, rows = _section_rows(path, lines, start, n, sections)
    ncols = len(rows.split("\n", 1)[0].split("#")[0].split())
    word = comment.split()[0] if comment else ""
    style = atom_style or (word if word in STYLES or word in _OTHER_STYLES else None)
    columns = _columns(path, style, ncols, first)
    data, _ = parse_rows(path, rows, nrows=n, ncols=len(columns), first_line=first, comments="#")
    col = {c: k for k, c in enumerate(columns)}
    ids = data[:, col["id"]]
    order = np.argsort(ids, kind="stable")
    data = data[order]
    types, names = lammps_types(path, data[:, col["type"]], line=first, ntypes=counts.get("atom types", 0))
    attributes: dict[str, np.ndarray] = {"id": data[:, col["id"]].astype(np.int64)}
    if "mol" in col:
        attributes["molecule"] = data[:, col["mol"]].astype(np.int64)
    if "q" in col:
        attributes["charge"] = data[:, col["q"]]
    if "density" in col:
        attributes["density"] = data[:, col["density"]]
    if "mux" in col:
        attributes["dipole"] = data[:, [col["mux"], col["muy"], col["muz"]]]
    if "ix" in col:
        attributes["image"] = data[:, [col["ix"], col["iy"], col["iz"]]].astype(np.int64)
    if "Masses" in sections:
        mfirst, mrows = _section_rows(path, lines, sections["Masses"][0], len(names), sections)
        masses, _ = parse_rows(path, mrows, nrows=len(names), ncols=2, first_line=mfirst, comments="#",
                               what="Masses")
        table = np.zeros(len(names))
        t = masses[:, 0].astype(np.int64)
        if t.min() < 1 or t.max() > len(names):
            raise ReadError(path, "Masses refers to a type that does not exist", line=mfirst)
        table[t - 1] = masses[:, 1]
        attributes["mass"] = table[types]
    if "Velocities" in sections:
        vfirst, vrows = _section_rows(path, lines, sections["Velocities"][0], n, sections)
        nv = len(vrows.split("\n", 1)[0].split("#")[0].split())
        vel, _ = parse_rows(path, vrows, nrows=n, ncols=max(nv, 4), first_line=vfirst, comments="#",
                            what="Velocities")
        vorder = np.argsort(vel[:, 0], kind="stable")
        if not np.array_equal(vel[vorder, 0], data[:, col["id"]]):
            raise ReadError(path, "Velocities ids do not match Atoms ids", line=vfirst)
        attributes["velocity"] = vel[vorder][:, 1:4]
    file_radii = data[:, col["diameter"]] / 2 if "diameter" in col else None
    r = RadiusPolicy(path, radius, radii).resolve(n, file_radii, types, names)
    box = None
    if len(bounds) == 3:
        box = np.array([[bounds[a][0] for a in "xyz"], [bounds[a][1] for a in "xyz"]])
    frame = make_frame(path, None, positions=data[:, [col["x"], col["y"], col["z"]]], radii=r,
                       types=types, type_names=names, attributes=attributes, box=box)
    return Scene([frame], source=str(path), metadata={"format": "lammps-data", "atom_style": columns_style(columns)})


def columns_style(columns: tuple[str, ...]) -> str:
    base = columns[:-3] if columns[-1] == "iz" else columns
    return next(s for s, c in STYLES.items() if c == base)


def _header_line(path: Path, body: str, lineno: int, counts: dict[str, int],
                 bounds: dict[str, tuple[float, float]]) -> None:
    f = body.split()
    if len(f) == 4 and f[2:] in (["xlo", "xhi"], ["ylo", "yhi"], ["zlo", "zhi"]):
        if not (is_number(f[0]) and is_number(f[1])):
            raise ReadError(path, f"box bounds are not numbers: {body[:60]!r}", line=lineno)
        lo, hi = float(f[0]), float(f[1])
        if not (np.isfinite(lo) and np.isfinite(hi)):
            raise ReadError(path, f"box bounds are not finite: {body[:60]!r}", line=lineno)
        bounds[f[2][0]] = (lo, hi)
    elif len(f) == 6 and f[3:] == ["xy", "xz", "yz"]:
        pass  # tilt: the box is stored as its orthogonal lo/hi (see docs/io.md)
    elif len(f) >= 2 and f[0].isdigit():
        counts[" ".join(f[1:])] = int(f[0])
    elif f and f[0].lstrip("+-").replace(".", "", 1).isdigit():
        pass  # other numeric header keywords (ellipsoids, extra/atom) are not needed
    else:
        raise ReadError(path, f"unexpected header line {body[:60]!r} (expected 'N atoms', 'xlo xhi', ... "
                        "or a section name)", line=lineno)


def _section_rows(path: Path, lines: list[str], start: int, n: int,
                  sections: dict[str, tuple[int, str]]) -> tuple[int, str]:
    """(1-based first line, text of the ``n`` rows) of the section whose keyword is at ``start``."""
    i = start + 1
    while i < len(lines) and not lines[i].strip():
        i += 1
    stop = min([s for s, _ in sections.values() if s > start] + [len(lines)])
    rows = lines[i:min(i + n, stop)]
    rest = [ln for ln in lines[i + n:stop] if ln.strip()]
    name = lines[start].split("#")[0].strip()
    if len(rows) < n or any(not r.strip() for r in rows):
        got = next((k for k, r in enumerate(rows) if not r.strip()), len(rows))
        raise ReadError(path, f"section {name} has {got} rows, the header says {n}", line=i + 1 + got)
    if rest:
        raise ReadError(path, f"section {name} has more rows than the {n} the header says",
                        line=i + n + 1 + next(k for k, ln in enumerate(lines[i + n:stop]) if ln.strip()))
    return i + 1, "\n".join(rows) + "\n"


def _columns(path: Path, style: str | None, ncols: int, line: int) -> tuple[str, ...]:
    image = ("ix", "iy", "iz")
    if style is not None:
        if style not in STYLES:
            raise ReadError(path, f"atom style {style!r} is not supported (supported: {', '.join(STYLES)})",
                            line=line - 2)
        base = STYLES[style]
        if ncols == len(base) + 3:
            return base + image
        if ncols != len(base):
            raise ReadError(path, f"atom style {style} has {len(base)} columns (or {len(base) + 3} with image "
                            f"flags), found {ncols}", line=line)
        return base
    fits = [s for s, c in STYLES.items() if ncols in (len(c), len(c) + 3)]
    distinct = {STYLES[s] for s in fits}
    if len(distinct) == 1:
        base = STYLES[fits[0]]
        return base if ncols == len(base) else base + image
    if not fits:
        raise ReadError(path, f"{ncols} columns in Atoms fit no supported atom style", line=line)
    raise ReadError(path, f"cannot tell the atom style from {ncols} columns ({' or '.join(fits)}); "
                    "add '# style' after 'Atoms' or pass atom_style=", line=line)


def sniff(head: bytes) -> bool:
    """A free first line, then header lines such as ``N atoms`` and ``xlo xhi``."""
    lines = head.split(b"\n")[1:40]
    return any(ln.split(b"#")[0].split()[1:] == [b"atoms"] for ln in lines) and \
        any(b"xlo xhi" in ln for ln in lines) or (b"\nAtoms" in head and any(
            ln.split(b"#")[0].split()[1:] == [b"atoms"] for ln in lines))


register(Format("lammps-data", (".data", ".lmp", ".lammps"), read_lammps_data, sniff, ("atom_style",),
                "LAMMPS data file"))
