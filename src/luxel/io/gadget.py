"""Gadget / AREPO / SWIFT HDF5 snapshots (format 3), read directly with h5py.

A snapshot has a ``/Header`` group (attributes ``NumPart_ThisFile``, ``MassTable``,
``BoxSize``, ``Time``, ``Redshift``) and one group ``/PartTypeK`` per particle type
(0 gas, 1 dark matter, 2-3 others, 4 stars, 5 black holes) with ``Coordinates`` (N_K, 3).
All types present (or those named by ``particle_types=[0, 4]``) become one frame: types are
``PartType0`` ... in file order, attributes the other per-particle datasets (``ParticleIDs``,
``Velocities`` -> ``velocity``, ``Masses`` -> ``mass`` (from ``MassTable`` where a type has
no masses), ``Density``, ``InternalEnergy``, ...; a dataset missing from some types is 0 for
those). Radii: ``SmoothingLength`` where stored (Gadget/SWIFT gas); else, for AREPO gas
with ``Masses`` and ``Density``, the radius of the sphere of the cell's volume
(3 m / (4 pi rho))^(1/3); else by type (``radii={"PartType1": 50.0}``) / ``radius=`` /
1.0 with a warning. Positions keep the code length unit (``length_unit`` in the metadata
gives ``UnitLength_in_cm`` where the file states it). Multi-file snapshots (``snap.0.hdf5``,
``snap.1.hdf5``, ...) are read one file at a time.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ReadError
from ..scene import Scene
from ._registry import RadiiMap, RadiusPolicy, make_frame

_NAMES = {"Velocities": "velocity", "Masses": "mass", "ParticleIDs": "id", "Coordinates": "position"}


def is_gadget(f: Any) -> bool:
    """Does the open h5py file ``f`` hold a Gadget-style snapshot?"""
    return "Header" in f and any(k.startswith("PartType") and "Coordinates" in f[k] for k in f.keys())


def _unit(f: Any) -> str:
    for group in ("Units", "Header", "Parameters"):
        if group in f and "UnitLength_in_cm" in f[group].attrs:
            return f"code units (UnitLength_in_cm = {float(np.ravel(f[group].attrs['UnitLength_in_cm'])[0]):.6g})"
    return "code units (the file does not say; Gadget's default is kpc/h)"


def read_gadget(path: Path, f: Any, *, radius: float | None = None, radii: RadiiMap = None,
                particle_types: Sequence[int] | None = None) -> Scene:
    """One frame from the open h5py file ``f`` of ``path`` (see the module docstring)."""
    groups = sorted((k for k in f.keys() if k.startswith("PartType") and "Coordinates" in f[k]),
                    key=lambda k: int(k[8:]) if k[8:].isdigit() else 99)
    if particle_types is not None:
        want = {f"PartType{int(t)}" for t in particle_types}
        missing = want - set(groups)
        if missing:
            raise ReadError(path, f"particle_types: no {', '.join(sorted(missing))} in the snapshot "
                            f"(it has {', '.join(groups)})")
        groups = [g for g in groups if g in want]
    header = f["Header"].attrs
    table = np.ravel(header.get("MassTable", np.zeros(6))).astype(np.float64)
    pos, types, per = [], [], []
    for t, g in enumerate(groups):
        c = np.asarray(f[g]["Coordinates"], dtype=np.float64)
        if c.ndim != 2 or c.shape[1] != 3:
            raise ReadError(path, f"/{g}/Coordinates has shape {c.shape}, expected (N, 3)")
        pos.append(c)
        types.append(np.full(len(c), t, dtype=np.int32))
        per.append({k: f[g][k] for k in f[g].keys() if k != "Coordinates"})
    if not pos or sum(len(c) for c in pos) == 0:
        raise ReadError(path, "the snapshot holds no particles")
    n = sum(len(c) for c in pos)
    keys = sorted({k for d in per for k, v in d.items()
                   if hasattr(v, "shape") and v.dtype.kind in "iuf" and v.ndim in (1, 2)})
    attributes: dict[str, np.ndarray] = {}
    for k in keys:
        parts, width = [], None
        for c, d in zip(pos, per):
            if k in d and d[k].shape[0] == len(c):
                a = np.asarray(d[k])
                width = a.shape[1:] if width is None else width
                parts.append(a.astype(np.float64) if a.dtype.kind == "f" else a.astype(np.int64))
            else:
                parts.append(None)
        if width is None or any(p is not None and p.shape[1:] != width for p in parts):
            continue
        fill = [p if p is not None else np.zeros((len(c),) + width) for p, c in zip(parts, pos)]
        attributes[_NAMES.get(k, k)] = np.concatenate(fill)
    gid = [int(g[8:]) if g[8:].isdigit() else -1 for g in groups]
    if "mass" in attributes or np.any(table):
        mass = attributes.get("mass", np.zeros(n)).astype(np.float64)
        start = 0
        for c, d, k in zip(pos, per, gid):
            if "Masses" not in d and 0 <= k < len(table):
                mass[start:start + len(c)] = table[k]
            start += len(c)
        attributes["mass"] = mass
    t = np.concatenate(types)
    names = tuple(groups)
    file_r = np.full(n, np.nan)
    start = 0
    for c, d in zip(pos, per):
        sl = slice(start, start + len(c))
        if "SmoothingLength" in d:
            file_r[sl] = np.asarray(d["SmoothingLength"], dtype=np.float64)
        elif "Masses" in d and "Density" in d:
            rho = np.asarray(d["Density"], dtype=np.float64)
            m = np.asarray(d["Masses"], dtype=np.float64)
            with np.errstate(divide="ignore", invalid="ignore"):
                file_r[sl] = np.cbrt(3 * m / (4 * np.pi * rho))
        start += len(c)
    policy = RadiusPolicy(path, radius, radii)
    if np.all(np.isfinite(file_r) & (file_r > 0)):
        r = file_r
    else:  # the types without radii of their own: by type / option
        need = ~(np.isfinite(file_r) & (file_r > 0))
        used, sub = np.unique(t[need], return_inverse=True)
        r = file_r.copy()
        r[need] = np.broadcast_to(policy.resolve(int(need.sum()), None, sub.astype(np.int32),
                                                 [names[k] for k in used]), (int(need.sum()),))
    box = None
    size = np.ravel(header.get("BoxSize", [0.0])).astype(np.float64)
    if size.size in (1, 3) and np.all(size > 0):
        box = np.stack([np.zeros(3), np.broadcast_to(size, (3,)).astype(np.float64)])
    frame = make_frame(path, None, positions=np.concatenate(pos), radii=r, types=t, type_names=names,
                       attributes=attributes, box=box)
    meta = {"format": "gadget", "length_unit": _unit(f)}
    for key in ("Time", "Redshift"):
        if key in header:
            meta[key.lower()] = float(np.ravel(header[key])[0])
    return Scene([frame], source=str(path), metadata=meta)
