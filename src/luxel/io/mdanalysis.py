"""MDAnalysis: :func:`from_mdanalysis` (a ``Universe`` or an ``AtomGroup``) and the readers of
PDB, PDBx/mmCIF, GROMACS GRO/XTC/TRR, CHARMM/NAMD DCD and AMBER NetCDF trajectories through
it (``pip install 'luxel[mdanalysis]'``, or ``luxel[md]``).

A trajectory without its own topology (XTC, TRR, DCD, NetCDF) takes one:
``luxel.read("traj.xtc", topology="conf.gro")`` (GRO, PDB, TPR, PSF, PRMTOP, ... : whatever
MDAnalysis reads as a topology). Frames stay lazy: frame k is read (MDAnalysis seeks with its
offsets) when asked for. Positions are in Å (MDAnalysis converts every format to Å), radii
too. Types are the elements when the topology has them (else guessed from the atom names by
MDAnalysis' guesser, else the atom types); radii the elements' van der Waals radii (Alvarez
2013, :mod:`luxel.io._adapt`) unless ``radii=`` / ``radius=``. Attributes, where the
topology or the frame has them: ``charge``, ``mass``, ``resid``, ``segindex``, ``velocity``
(Å/ps), ``force`` (kJ/(mol Å)). The box is the unit cell when it is orthogonal.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ReadError
from ..scene import Frame, Scene
from ._adapt import element_radii, guarded_lazy, normalize_element, orthogonal_box, require
from ._registry import Format, make_frame, names_to_types, register

#: Formats that carry no atoms of their own and need ``topology=``.
NEEDS_TOPOLOGY = {"xtc", "trr", "dcd", "netcdf"}


def _elements(ag: Any) -> np.ndarray | None:
    el = getattr(ag, "elements", None)
    if el is not None and all(str(e).strip() for e in el):
        return np.array([normalize_element(e) for e in el], dtype=object)
    names = getattr(ag, "names", None)
    if names is None:
        return None
    try:  # MDAnalysis >= 2.8
        from MDAnalysis.guesser.default_guesser import DefaultGuesser

        guessed = DefaultGuesser(None).guess_types(atom_types=names)
    except Exception:
        try:
            from MDAnalysis.topology.guessers import guess_types

            guessed = guess_types(names)
        except Exception:
            return None
    return np.array([normalize_element(e) for e in guessed], dtype=object)


def _static(ag: Any) -> dict[str, np.ndarray]:
    out = {}
    for attr, name, dtype in (("charges", "charge", np.float64), ("masses", "mass", np.float64),
                              ("resids", "resid", np.int64), ("segindices", "segindex", np.int64)):
        v = getattr(ag, attr, None)
        if v is not None:
            try:
                out[name] = np.asarray(v, dtype=dtype).copy()
            except (TypeError, ValueError):
                continue
    return out


def from_mdanalysis(universe_or_atomgroup: Any, *, radius: float | None = None,
                    radii: Mapping[str | int, float] | None = None) -> Scene:
    """A lazy :class:`~luxel.Scene` over the trajectory of an MDAnalysis ``Universe`` (all
    atoms) or ``AtomGroup`` (those atoms), one frame per time step, in Å.

    ``radii`` maps a type name (element, e.g. ``{"O": 1.4}``) to a radius and overrides the
    element's van der Waals radius; ``radius`` sets every other particle. Reading frame k
    moves the universe's trajectory to frame k. See :mod:`luxel.io.mdanalysis`.
    """
    return scene_from_universe(universe_or_atomgroup, "MDAnalysis Universe", {"format": "mdanalysis"},
                               radius=radius, radii=radii)


def scene_from_universe(obj: Any, source: str, metadata: Mapping[str, Any], *, radius: float | None,
                        radii: Mapping[str | int, float] | None) -> Scene:
    """:func:`from_mdanalysis`, naming ``source`` in messages."""
    ag = getattr(obj, "atoms", None)
    if ag is None or not hasattr(ag, "positions") or not hasattr(obj, "universe"):
        raise ReadError(source, f"from_mdanalysis needs a Universe or an AtomGroup, got {type(obj).__name__}")
    u = obj.universe
    n = len(ag)
    if n == 0:
        raise ReadError(source, "no atoms (an empty AtomGroup)")
    elements = _elements(ag)
    labels = elements if elements is not None else np.asarray(getattr(ag, "types", ["X"] * n)).astype(str)
    types, names = names_to_types(labels)
    static = _static(ag)
    warned = [False]
    r = element_radii(source, n, types, names, elements, radius=radius, radii=radii,
                      extra="mdanalysis", warned=warned)
    traj = u.trajectory

    def load(k: int) -> Frame:
        ts = traj[k]
        attributes = dict(static)
        if getattr(ts, "has_velocities", False):
            attributes["velocity"] = np.asarray(ag.velocities, dtype=np.float64)
        if getattr(ts, "has_forces", False):
            attributes["force"] = np.asarray(ag.forces, dtype=np.float64)
        dims = ts.dimensions
        box = None if dims is None else orthogonal_box(dims[:3], dims[3:])
        return make_frame(Path(source), k, positions=np.asarray(ag.positions, dtype=np.float64),
                          radii=r, types=types, type_names=names, attributes=attributes, box=box)

    meta = {**metadata, "length_unit": "Å", "n_atoms": n}
    return guarded_lazy(source, len(traj), load, meta, "MDAnalysis")


def read_with_mdanalysis(path: Path, mda_format: str | None, name: str, *, radius: float | None = None,
                         radii: Mapping[str | int, float] | None = None,
                         topology: str | os.PathLike[str] | None = None) -> Scene:
    """``MDAnalysis.Universe([topology,] path)`` as a lazy Scene (see the module docstring)."""
    mda = require("MDAnalysis", "mdanalysis", path)
    if topology is None and name in NEEDS_TOPOLOGY:
        raise ReadError(path, f"{name.upper()} trajectories hold no atom names or types: pass "
                        "topology=FILE (--topology FILE), e.g. a GRO, PDB, TPR, PSF or PRMTOP file")
    if topology is not None and not Path(topology).is_file():
        raise ReadError(topology, "no such topology file")
    kwargs = {} if mda_format is None else {"format": mda_format}
    try:
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # MDAnalysis warns about guessed attributes, missing boxes...
            u = mda.Universe(str(topology), str(path), **kwargs) if topology is not None else \
                mda.Universe(str(path), **kwargs)
    except ImportError as exc:
        raise ReadError(path, f"MDAnalysis needs another package for this format ({exc}); "
                        "install it with: pip install 'luxel[mdanalysis]'") from None
    except Exception as exc:  # MDAnalysis raises anything on a bad file
        what = f" with topology {topology}" if topology is not None else ""
        raise ReadError(path, f"MDAnalysis cannot read it{what}: {type(exc).__name__}: {exc}") from None
    meta = {"format": name, "reader": "MDAnalysis", **({"topology": str(topology)} if topology else {})}
    scene = scene_from_universe(u, str(path), meta, radius=radius, radii=radii)
    scene[0]  # noqa: B018 - a file whose first frame cannot be read is an error now
    return scene


def _reader(mda_format: str | None, name: str):
    def read(path: Path, *, radius: float | None = None, radii=None, topology=None) -> Scene:
        return read_with_mdanalysis(path, mda_format, name, radius=radius, radii=radii, topology=topology)
    read.__doc__ = f"Read a {name} file through MDAnalysis (see :mod:`luxel.io.mdanalysis`)."
    return read


def read_cif(path: Path, *, radius: float | None = None, radii=None) -> Scene:
    """PDBx/mmCIF (``_atom_site.Cartn_x``) through MDAnalysis (with gemmi), else a
    crystallographic CIF through ASE."""
    with open(path, "rb") as fh:
        text = fh.read()
    if b"_atom_site.Cartn_x" in text:
        return read_with_mdanalysis(path, "MMCIF", "mmcif", radius=radius, radii=radii)
    from .ase_io import read_with_ase

    return read_with_ase(path, "cif", radius=radius, radii=radii, name="cif")


_PDB_RECORDS = (b"HEADER", b"TITLE ", b"COMPND", b"REMARK", b"CRYST1", b"MODEL ", b"ATOM  ", b"HETATM")


def _sniff_pdb(head: bytes) -> bool:
    lines = head.split(b"\n")[:50]
    return bool(lines) and lines[0].startswith(_PDB_RECORDS) and any(
        ln.startswith((b"ATOM  ", b"HETATM")) for ln in lines)


def _sniff_dcd(head: bytes) -> bool:
    return head[4:8] == b"CORD" and head[:4] in (b"T\x00\x00\x00", b"\x00\x00\x00T")


_T = ("topology",)
register(Format("pdb", (".pdb", ".ent"), _reader("PDB", "pdb"), _sniff_pdb, _T, "Protein Data Bank (MDAnalysis)"))
register(Format("gro", (".gro",), _reader("GRO", "gro"), lambda head: False, _T, "GROMACS GRO (MDAnalysis)"))
register(Format("xtc", (".xtc",), _reader("XTC", "xtc"), lambda head: head[:4] == b"\x00\x00\x07\xcb", _T,
                "GROMACS XTC trajectory (MDAnalysis; needs topology=)"))
register(Format("trr", (".trr",), _reader("TRR", "trr"), lambda head: head[:4] == b"\x00\x00\x07\xc9", _T,
                "GROMACS TRR trajectory (MDAnalysis; needs topology=)"))
register(Format("dcd", (".dcd",), _reader("DCD", "dcd"), _sniff_dcd, _T,
                "CHARMM/NAMD DCD trajectory (MDAnalysis; needs topology=)"))
register(Format("netcdf", (".nc", ".ncdf", ".netcdf"), _reader("NCDF", "netcdf"),
                lambda head: head[:4] in (b"CDF\x01", b"CDF\x02"), _T,
                "AMBER NetCDF trajectory (MDAnalysis; needs topology=)"))
register(Format("cif", (".cif", ".mmcif"), read_cif, lambda head: False, (),
                "PDBx/mmCIF (MDAnalysis + gemmi) or crystallographic CIF (ASE)"))
