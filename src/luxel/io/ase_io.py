"""ASE: :func:`from_ase` (an ``ase.Atoms``, a list of them or an ``ase.io.Trajectory``) and
the readers of VASP POSCAR/CONTCAR and XDATCAR, CIF and extended CFG files through
``ase.io`` (``pip install 'luxel[ase]'``, or ``luxel[md]``).

Each Atoms becomes a frame: positions in Å; types are the chemical symbols (in order of first
appearance); radii are the elements' van der Waals radii (Alvarez 2013, see
:mod:`luxel.io._adapt`) unless ``radii=`` / ``radius=`` say otherwise; attributes:
``atomic_number``, ``mass``, ``velocity`` (when the Atoms has momenta; Å per ASE time unit),
``charge`` (initial charges, when any is non-zero), ``tag`` (when any is non-zero) and the
other numeric per-atom arrays under their ASE names. The box is the cell when it is
orthogonal (origin: the cell displacement). A list or trajectory stays lazy: frame k is
converted when asked for.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ReadError
from ..scene import Frame, Scene
from ._adapt import element_radii, guarded_lazy, numeric_attributes, orthogonal_box, require
from ._registry import Format, make_frame, names_to_types, register

_SKIP = {"numbers", "positions", "momenta", "initial_charges", "tags", "masses", "initial_magmoms"}


def atoms_frame(atoms: Any, where: str, frame: int | None, *, radius: float | None = None,
                radii: Mapping[str | int, float] | None = None, warned: list[bool] | None = None) -> Frame:
    """One ``ase.Atoms`` as a :class:`~luxel.Frame` (positions (N, 3) in Å)."""
    if not hasattr(atoms, "get_positions") or not hasattr(atoms, "get_chemical_symbols"):
        raise ReadError(where, f"not an ase.Atoms: {type(atoms).__name__}", frame=frame)
    n = len(atoms)
    if n == 0:
        raise ReadError(where, "no atoms", frame=frame)
    symbols = atoms.get_chemical_symbols()
    types, names = names_to_types(symbols)
    arrays = atoms.arrays
    attributes: dict[str, np.ndarray] = {"atomic_number": np.asarray(atoms.numbers, dtype=np.int64),
                                         "mass": np.asarray(atoms.get_masses(), dtype=np.float64)}
    if "momenta" in arrays:
        attributes["velocity"] = np.asarray(atoms.get_velocities(), dtype=np.float64)
    if "initial_charges" in arrays and np.any(arrays["initial_charges"] != 0):
        attributes["charge"] = np.asarray(arrays["initial_charges"], dtype=np.float64)
    if "tags" in arrays and np.any(arrays["tags"] != 0):
        attributes["tag"] = np.asarray(arrays["tags"], dtype=np.int64)
    attributes.update(numeric_attributes({k: v for k, v in arrays.items() if k not in _SKIP}, n))
    own = None
    for key in ("radius", "radii"):
        if key in attributes:
            own = attributes[key].astype(np.float64)
    if own is None and "diameter" in attributes:
        own = attributes["diameter"].astype(np.float64) / 2
    r = own if own is not None and radii is None and radius is None else element_radii(
        where, n, types, names, symbols, radius=radius, radii=radii, extra="ase", warned=warned)
    box = None
    cell = atoms.cell
    if cell.rank == 3 and cell.orthorhombic:
        box = orthogonal_box(cell.lengths(), origin=atoms.get_celldisp().reshape(3))
    return make_frame(Path(where), frame, positions=atoms.get_positions(), radii=r, types=types,
                      type_names=names, attributes=attributes, box=box)


def from_ase(atoms_or_trajectory: Any, *, radius: float | None = None,
             radii: Mapping[str | int, float] | None = None) -> Scene:
    """A :class:`~luxel.Scene` from an ``ase.Atoms`` (one frame) or a sequence of them (a
    list, an ``ase.io.Trajectory``: lazy, frame k converted when first asked for).

    Positions and radii are in Å. ``radii`` maps a chemical symbol (or 0-based type index)
    to a radius and overrides the element's van der Waals radius for that type; ``radius``
    sets every other particle. See :mod:`luxel.io.ase_io`.
    """
    return scene_from_atoms(atoms_or_trajectory, "ASE Atoms", {"format": "ase", "length_unit": "Å"},
                            radius=radius, radii=radii)


def scene_from_atoms(obj: Any, source: str, metadata: Mapping[str, Any], *, radius: float | None,
                     radii: Mapping[str | int, float] | None) -> Scene:
    """:func:`from_ase` naming ``source`` in messages; one Atoms is converted at once."""
    warned = [False]
    if hasattr(obj, "get_positions"):
        return Scene([atoms_frame(obj, source, None, radius=radius, radii=radii, warned=warned)],
                     source=source, metadata=metadata)
    if not (hasattr(obj, "__len__") and hasattr(obj, "__getitem__")):
        raise ReadError(source, f"from_ase needs an ase.Atoms or a sequence of them, got {type(obj).__name__}")
    n = len(obj)
    if n == 0:
        raise ReadError(source, "no frames (an empty sequence of Atoms)")
    return guarded_lazy(source, n, lambda k: atoms_frame(obj[k], source, k, radius=radius, radii=radii,
                                                         warned=warned), metadata, "ASE")


def read_with_ase(path: Path, ase_format: str, *, radius: float | None = None,
                  radii: Mapping[str | int, float] | None = None, name: str) -> Scene:
    """All frames of ``path`` through ``ase.io.read(path, index=":", format=ase_format)``
    (the file is parsed whole; frames are converted to luxel frames on demand)."""
    aio = require("ase.io", "ase", path)
    try:
        images = aio.read(str(path), index=":", format=ase_format)
    except Exception as exc:  # ASE's parsers raise anything on a bad file
        raise ReadError(path, f"ASE cannot read it as {ase_format}: {type(exc).__name__}: {exc}") from None
    if not isinstance(images, list):
        images = [images]
    if not images:
        raise ReadError(path, f"ASE found no structure in it (format {ase_format})")
    meta = {"format": name, "length_unit": "Å", "reader": f"ase.io.read (format {ase_format!r})"}
    return scene_from_atoms(images[0] if len(images) == 1 else images, str(path), meta,
                            radius=radius, radii=radii)


def _reader(ase_format: str, name: str):
    def read(path: Path, *, radius: float | None = None, radii=None) -> Scene:
        return read_with_ase(path, ase_format, radius=radius, radii=radii, name=name)
    read.__doc__ = f"Read ``path`` with ``ase.io.read(..., format={ase_format!r})`` (see the module)."
    return read


def _sniff_xdatcar(head: bytes) -> bool:
    lines = head.split(b"\n")
    return any(ln.startswith(b"Direct configuration=") for ln in lines[:60])


def _sniff_cfg(head: bytes) -> bool:
    return head.lstrip().startswith(b"Number of particles =")


register(Format("vasp", ("POSCAR", "CONTCAR", ".poscar", ".vasp"), _reader("vasp", "vasp"),
                lambda head: False, (), "VASP POSCAR/CONTCAR (ASE)"))
register(Format("xdatcar", ("XDATCAR", ".xdatcar"), _reader("vasp-xdatcar", "xdatcar"), _sniff_xdatcar,
                (), "VASP XDATCAR trajectory (ASE)"))
register(Format("cfg", (".cfg",), _reader("cfg", "cfg"), _sniff_cfg, (), "extended CFG, AtomEye (ASE)"))
