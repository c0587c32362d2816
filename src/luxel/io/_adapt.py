"""Helpers shared by the adapters to other libraries (ASE, MDAnalysis, MDTraj, OVITO, meshio).

- :func:`require`: import an optional package, or a ReadError naming the extra to install;
- :func:`element_radii`: radii from element symbols (van der Waals radii of S. Alvarez,
  "A cartography of the van der Waals territories", Dalton Trans. 42, 8617 (2013),
  doi:10.1039/C3DT50599E, the table ASE carries as ``ase.data.vdw_alvarez``), with the
  ``radii=`` / ``radius=`` overrides;
- :func:`orthogonal_box`: a luxel box (2, 3) from a cell when the cell is orthogonal;
- :func:`guarded_lazy`: a lazy Scene whose loader turns any library error into a ReadError
  naming the source and the frame, and runs one load at a time (trajectory readers seek).
"""

from __future__ import annotations

import importlib
import logging
import threading
from collections.abc import Callable, Mapping, Sequence
from types import ModuleType
from typing import Any

import numpy as np

from ..errors import LuxelError, ReadError
from ..scene import Frame, Scene

log = logging.getLogger("luxel.io")

#: Unit of the van der Waals table (Å); adapters pass their length unit per Å.
TABLE_UNIT = "Å"


def require(module: str, extra: str, where: object = None, what: str = "") -> ModuleType:
    """``importlib.import_module(module)``, or a ReadError saying which extra to install."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        need = what or f"this needs the optional package {module.split('.')[0]!r}"
        raise ReadError(where, f"{need} ({exc}); install it with: pip install 'luxel[{extra}]'") from None


def _vdw_table(where: object, extra: str) -> tuple[dict[str, int], np.ndarray]:
    data = require("ase.data", extra, where, "element radii need ASE's van der Waals table")
    alvarez = require("ase.data.vdw_alvarez", extra, where, "element radii need ASE's van der Waals table")
    return data.atomic_numbers, np.asarray(alvarez.vdw_radii, dtype=np.float64)


def normalize_element(symbol: object) -> str:
    """'CL' / 'cl' / ' Cl ' -> 'Cl'; '' for none."""
    s = str(symbol).strip()
    return s[:1].upper() + s[1:].lower() if s else ""


def element_radii(
    where: object,
    n: int,
    types: np.ndarray,
    type_names: Sequence[str],
    elements: Sequence[str] | np.ndarray | None,
    *,
    radius: float | None,
    radii: Mapping[str | int, float] | None,
    per_angstrom: float = 1.0,
    extra: str = "md",
    warned: list[bool] | None = None,
) -> np.ndarray:
    """Radii (N,) for particles that have element symbols but no radii of their own.

    In order: ``radii=`` by type name (a str key; an int key is the 0-based type index)
    for the types it names; else ``radius=`` for every other particle; else the van der
    Waals radius of the element (Alvarez 2013, in Å, times ``per_angstrom`` to give the
    source's length unit: 0.1 for nm); else 1.0, with one warning.
    """
    out = np.full(n, np.nan)
    if radii is not None:
        if not isinstance(radii, Mapping):
            raise ReadError(where, f"radii= must be a mapping of type to radius, got {type(radii).__name__}")
        for k, name in enumerate(type_names):
            for key, value in radii.items():
                if str(key) == name or isinstance(key, (int, np.integer)) and int(key) == k \
                        and str(key) not in type_names:
                    out[types == k] = float(value)
    todo = np.isnan(out)
    if todo.any() and radius is not None:
        out[todo] = float(radius)
        todo[:] = False
    if todo.any() and elements is not None:
        numbers, table = _vdw_table(where, extra)
        el = np.asarray(elements, dtype=object)
        uniq = {normalize_element(e) for e in el[todo]}
        lookup = {e: table[numbers[e]] * per_angstrom if e in numbers and numbers[e] < len(table)
                  else np.nan for e in uniq}
        out[todo] = [lookup[normalize_element(e)] for e in el[todo]]
        todo = np.isnan(out)
    if todo.any():
        if warned is None or not warned[0]:
            unknown = sorted({str(e) for e in np.asarray(elements, dtype=object)[todo]}) if elements is not None else []
            log.warning("no radii for %d particle(s) in %s%s; using radius 1.0 (pass radius= or radii= "
                        "to change)", int(todo.sum()), where,
                        f" (unknown elements: {', '.join(unknown[:8])})" if unknown else "")
            if warned is not None:
                warned[0] = True
        out[todo] = 1.0
    return out


def orthogonal_box(lengths: np.ndarray | None, angles: np.ndarray | None = None,
                   origin: np.ndarray | None = None) -> np.ndarray | None:
    """(2, 3) box (lo, hi) of an orthogonal cell with edge ``lengths``; None otherwise."""
    if lengths is None:
        return None
    a = np.asarray(lengths, dtype=np.float64)
    if a.shape != (3,) or not np.all(np.isfinite(a)) or np.any(a <= 0):
        return None
    if angles is not None and not np.allclose(np.asarray(angles, dtype=np.float64), 90.0, atol=1e-4):
        return None
    lo = np.zeros(3) if origin is None else np.asarray(origin, dtype=np.float64)
    return np.stack([lo, lo + a])


def guarded_lazy(where: str, n: int, load: Callable[[int], Frame], metadata: Mapping[str, Any],
                 library: str) -> Scene:
    """``Scene.lazy(n, load)``: one load at a time; a library error in frame k is a ReadError."""
    lock = threading.Lock()

    def guarded(k: int) -> Frame:
        with lock:
            try:
                with np.errstate(under="ignore"):
                    return load(k)
            except LuxelError:
                raise
            except Exception as exc:  # the library's own error: one clear line, not a traceback
                raise ReadError(where, f"{library} cannot read it: {type(exc).__name__}: {exc}",
                                frame=k) from exc

    return Scene.lazy(n, guarded, source=where, metadata=metadata)


def numeric_attributes(arrays: Mapping[str, Any], n: int) -> dict[str, np.ndarray]:
    """The numeric arrays of ``arrays`` with first dimension ``n`` (others are skipped)."""
    out: dict[str, np.ndarray] = {}
    for name, value in arrays.items():
        try:
            a = np.asarray(value)
        except Exception:
            continue
        if a.ndim >= 1 and a.shape[0] == n and (np.issubdtype(a.dtype, np.number) or a.dtype == bool):
            out[str(name)] = np.array(a, copy=True)
    return out
