"""Writing a :class:`~luxel.scene.Frame` into a frame group, and reading it back.

Frame group ``frames/KKKKK/``: arrays ``positions`` (N, 3) float32, ``radii`` (N,) float32,
``types`` (N,) int32, optional ``box`` (2, 3) float64, and a group ``attributes/`` with one
array per per-particle attribute; group attributes ``n``, ``type_names``, ``where``,
``source_frame``.
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np
import zarr
from zarr.codecs import ZstdCodec

from ..scene import Frame
from ._schema import ATTRIBUTES, StoreError

#: Rows per zarr chunk for per-particle arrays: ~3 MB of positions, small enough to stream.
ROWS_PER_CHUNK = 1 << 18

_SAFE_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.\-]*$")


def compressor() -> ZstdCodec:
    """The codec of every luxel array: fast zstd with a checksum, so a damaged chunk fails loudly."""
    return ZstdCodec(level=1, checksum=True)


def safe_name(name: str) -> bool:
    """Whether ``name`` can be a zarr node name as is (no '/', no leading '.' or '__')."""
    return bool(_SAFE_NAME.match(name)) and not name.startswith("__")


def write_array(group: zarr.Group, name: str, data: np.ndarray, rows: int = ROWS_PER_CHUNK,
                attributes: dict[str, Any] | None = None) -> zarr.Array:
    """Write ``data`` as array ``name`` of ``group``, chunked along its first axis by ``rows``."""
    data = np.asarray(data)
    if data.dtype.kind in "OV":
        raise StoreError(f"array {name!r} has dtype {data.dtype}, which a zarr store cannot hold")
    if data.dtype.kind == "U":
        # Variable-length UTF-8 has a Zarr v3 spec; fixed-width numpy unicode does not. The
        # numpy dtype is kept so that reading gives back the same array.
        attributes = dict(attributes or {}, numpy_dtype=data.dtype.str)
        data = data.astype(np.dtypes.StringDType())
    shape = data.shape
    if data.ndim == 0:
        chunks: tuple[int, ...] = ()
    else:
        # zarr needs chunk lengths >= 1, also for empty arrays.
        chunks = (max(1, min(shape[0], rows)),) + tuple(max(1, s) for s in shape[1:])
    kind = data.dtype.kind
    fill: Any = "" if kind in "UT" else (False if kind == "b" else 0)
    extra: dict[str, Any] = {} if kind in "UT" else {"compressors": compressor()}
    arr = group.create_array(name, shape=shape, chunks=chunks, dtype=data.dtype,
                             fill_value=fill, attributes=attributes, **extra)
    if data.size:
        arr[...] = data
    return arr


def write_frame(group: zarr.Group, frame: Frame, source_frame: int) -> None:
    """Write ``frame`` into the (new, empty) frame ``group``."""
    n = len(frame)
    write_array(group, "positions", frame.positions)
    write_array(group, "radii", frame.radii)
    write_array(group, "types", frame.types)
    if frame.box is not None:
        write_array(group, "box", np.asarray(frame.box, dtype=np.float64))
    ag = group.create_group(ATTRIBUTES)
    keys: dict[str, str] = {}
    for i, (name, value) in enumerate(frame.attributes.items()):
        key = name if safe_name(name) and name not in keys else f"attribute{i}"
        keys[key] = name
        try:
            write_array(ag, key, np.asarray(value))
        except StoreError as exc:
            raise StoreError(f"attribute {name!r}: {exc}") from None
    # The key -> name map keeps attribute names that are not valid zarr names, and the order.
    ag.attrs["names"] = keys
    group.attrs.update({
        "n": n,
        "type_names": list(frame.type_names),
        "where": frame.where,
        "source_frame": int(source_frame),
        "has_box": frame.box is not None,
    })


def read_frame(group: zarr.Group, where: str) -> Frame:
    """Load the frame stored in ``group`` (``where`` names it in messages and in ``Frame.where``)."""
    try:
        attrs = dict(group.attrs)
        n = int(attrs["n"])
        pos = group["positions"][...]
        radii = group["radii"][...]
        types = group["types"][...]
        box = group["box"][...] if attrs.get("has_box") else None
        attributes: dict[str, np.ndarray] = {}
        if ATTRIBUTES in group:
            ag = group[ATTRIBUTES]
            for key, name in dict(ag.attrs.get("names", {})).items():
                za = ag[key]
                a = za[...]
                if a.dtype.kind == "T":  # back to the fixed-width unicode that was written
                    nd = za.attrs.get("numpy_dtype")
                    a = a.astype(nd) if nd else np.array(a.tolist(), dtype=str).reshape(a.shape)
                attributes[str(name)] = a
    except StoreError:
        raise
    except KeyError as exc:
        raise StoreError(f"{where}: missing {exc} (the store is damaged)") from None
    except Exception as exc:  # zarr raises RuntimeError/ValueError/OSError for damaged chunks
        raise StoreError(f"{where}: cannot read the frame: {type(exc).__name__}: {exc}") from None
    if pos.shape != (n, 3) or radii.shape != (n,) or types.shape != (n,):
        raise StoreError(
            f"{where}: array shapes do not match n={n}: positions {pos.shape}, radii {radii.shape}, "
            f"types {types.shape} (the store is damaged)"
        )
    return Frame(pos, radii, types=types, type_names=attrs.get("type_names"),
                 attributes=attributes, box=box, where=where)
