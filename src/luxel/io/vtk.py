"""VTK particle files (DEM, MPM, SPH codes: LIGGGHTS, MercuryDPM, ...) through meshio
(``pip install 'luxel[dem]'``): legacy ``.vtk`` and XML unstructured grids ``.vtu``.

Each file is one frame: the points are the particles (2-D points get z = 0); point data
become attributes (names as stored). Radii from a point array named ``radius``/``radii``/
``r`` (any case), else ``diameter``/``d`` / 2, else by type / option (docs/io.md); types
from an integer array ``type``/``types``/``typeid``/``species``. Cells are ignored.
``.vtp`` (XML PolyData) is not read (meshio does not read it).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from ..errors import ReadError
from ..scene import Scene
from ._adapt import require
from ._registry import Format, RadiiMap, RadiusPolicy, int_types, make_frame, register

_RADIUS = ("radius", "radii", "r")
_DIAMETER = ("diameter", "d")
_TYPES = ("type", "types", "typeid", "species")


def _find(data: dict, names: tuple[str, ...]) -> str | None:
    lower = {k.lower(): k for k in data}
    return next((lower[n] for n in names if n in lower), None)


def read_vtk(path: Path, *, radius: float | None = None, radii: RadiiMap = None) -> Scene:
    """Read a ``.vtk`` / ``.vtu`` particle file with meshio (see the module docstring)."""
    meshio = require("meshio", "dem", path)
    quiet = logging.getLogger("meshio")
    level = quiet.level
    quiet.setLevel(logging.ERROR)
    try:
        mesh = meshio.read(str(path), file_format="vtu" if path.suffix.lower() == ".vtu" else "vtk")
    except (Exception, SystemExit) as exc:  # meshio raises anything on a bad file, even SystemExit
        why = f"{type(exc).__name__}: {exc}" if not isinstance(exc, SystemExit) else "malformed file"
        raise ReadError(path, f"meshio cannot read it as VTK: {why}") from None
    finally:
        quiet.setLevel(level)
    pts = np.asarray(mesh.points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[0] == 0:
        raise ReadError(path, "no points (particles) in the VTK file")
    if pts.shape[1] == 2:
        pts = np.column_stack([pts, np.zeros(len(pts))])
    n = len(pts)
    data = {str(k): np.asarray(v) for k, v in mesh.point_data.items()}
    attributes = {k: v for k, v in data.items()
                  if v.ndim >= 1 and v.shape[0] == n and np.issubdtype(v.dtype, np.number)}
    types, names = None, ("1",)
    tkey = _find(attributes, _TYPES)
    if tkey is not None and np.all(attributes[tkey] == np.round(attributes[tkey])) and attributes[tkey].ndim == 1:
        types, names = int_types(attributes.pop(tkey))
    file_radii = None
    rkey, dkey = _find(attributes, _RADIUS), _find(attributes, _DIAMETER)
    if rkey is not None and attributes[rkey].ndim == 1:
        file_radii = attributes[rkey].astype(np.float64)
    elif dkey is not None and attributes[dkey].ndim == 1:
        file_radii = attributes[dkey].astype(np.float64) / 2
    r = RadiusPolicy(path, radius, radii).resolve(n, file_radii, types, names)
    frame = make_frame(path, None, positions=pts, radii=r, types=types, type_names=names,
                       attributes=attributes)
    return Scene([frame], source=str(path), metadata={"format": "vtk", "reader": "meshio",
                                                      "length_unit": "as in the file"})


def _sniff(head: bytes) -> bool:
    return head.startswith(b"# vtk DataFile") or (b"<VTKFile" in head[:400] and b"UnstructuredGrid" in head[:400])


register(Format("vtk", (".vtk", ".vtu"), read_vtk, _sniff, (), "VTK legacy / XML unstructured grid (meshio)"))
