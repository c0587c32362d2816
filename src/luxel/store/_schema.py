"""Store schema: version numbers, names in the layout, JSON provenance helpers, the error type.

Everything here is plain Python; the zarr calls live in the other modules.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..errors import LuxelError, StoreError

#: Layout version written into the root attributes. Bump it (and add a migration) whenever a
#: reader of the old layout would misread the new one.
STORE_VERSION = 1

#: The texture encodings a bake may ask for.
PLT_DTYPES = ("uint8", "float16")

FRAMES = "frames"
PLTS = "plts"
REPS = "reps"
ATTRIBUTES = "attributes"

#: Arrays every frame group must hold (name -> (ndim, dtype kind)).
REQUIRED_FRAME_ARRAYS = {"positions": (2, "f"), "radii": (1, "f"), "types": (1, "i")}




def frame_key(k: int) -> str:
    """Group name of frame ``k`` under ``frames/`` (zero-padded so that listings sort)."""
    return f"{int(k):05d}"


def now() -> str:
    """The current time as an ISO 8601 UTC timestamp (seconds)."""
    return _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat()


def luxel_version() -> str:
    """The running luxel's version (imported late: luxel/__init__ may import the store)."""
    try:
        import luxel

        return str(luxel.__version__)
    except Exception:  # pragma: no cover - partially initialised package
        from importlib.metadata import PackageNotFoundError, version

        try:
            return version("luxel")
        except PackageNotFoundError:
            return "unknown"


def _jsonable(obj: Any) -> Any:
    """``obj`` as JSON-compatible builtins (numpy scalars/arrays, tuples, dataclasses, paths)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        d = {"type": type(obj).__name__}
        d.update({f.name: _jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)})
        return d
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return _jsonable(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        # JSON has no inf/nan; zarr attributes must stay valid JSON for other readers.
        return repr(obj)
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    if hasattr(obj, "__fspath__"):
        return str(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON-serialisable")


def to_json(obj: Any, what: str) -> Any:
    """``obj`` converted for storage as zarr attributes; StoreError naming ``what`` if impossible."""
    try:
        return json.loads(json.dumps(_jsonable(obj)))
    except (TypeError, ValueError) as exc:
        raise StoreError(f"{what} cannot be stored as JSON: {exc}") from None


def canonical(obj: Any) -> str:
    """Canonical JSON text of ``obj`` (sorted keys, no spaces): equal text means equal provenance."""
    return json.dumps(_jsonable(obj), sort_keys=True, separators=(",", ":"))


def _flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(d, Mapping):
        out: dict[str, Any] = {}
        for k, v in d.items():
            out.update(_flatten(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: d}


def describe_difference(old: Mapping[str, Any], new: Mapping[str, Any]) -> tuple[str, str]:
    """(what the store has, what was asked), listing only the keys that differ.

    Nested dictionaries are flattened to dotted keys (``sun.irradiance=2``); a key present on one
    side only shows as ``key=<unset>`` on the other.
    """
    fo, fn = _flatten(json.loads(canonical(old))), _flatten(json.loads(canonical(new)))
    keys = sorted(k for k in set(fo) | set(fn) if fo.get(k, ...) != fn.get(k, ...))

    def show(f: dict[str, Any]) -> str:
        return ", ".join(f"{k}={f[k]}" if k in f else f"{k}=<unset>" for k in keys)

    return show(fo), show(fn)
