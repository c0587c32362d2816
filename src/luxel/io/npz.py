"""NumPy ``.npz`` archives and ``.npy`` arrays.

``.npz``: ``positions`` (N, 3) or (T, N, 3) (also accepted: ``position``, ``pos``);
``radii`` (N,), (T, N) or a scalar (or ``radius``, or ``diameter`` / ``diameters`` halved);
optional ``types`` (N,) or (T, N) integers or strings, ``type_names`` (M,) strings, ``box``
(2, 3) or (T, 2, 3); every other array with leading dimension N (or T, N) is an attribute.
``.npy``: positions only, (N, 3) or (T, N, 3), memory-mapped so only the frame asked for is read.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from ..errors import ReadError
from ..scene import Frame, Scene
from ._registry import Format, lazy_scene, RadiiMap, RadiusPolicy, make_frame, names_to_types, register

_POS = ("positions", "position", "pos")
_RADII = ("radii", "radius")
_DIAM = ("diameter", "diameters")


def _frames_of(path: Path, name: str, a: np.ndarray, per_frame_ndim: int, t: int | None, n: int) -> int | None:
    """T if ``a`` is per frame (leading T), None if shared by all frames; ReadError if neither."""
    if a.ndim == per_frame_ndim + 1 and t is not None and a.shape[:2] == (t, n):
        return t
    if a.ndim == per_frame_ndim and (per_frame_ndim == 0 or a.shape[0] == n):
        return None
    raise ReadError(path, f"array {name!r} has shape {a.shape}; expected leading dimension {n}"
                    f"{f' or ({t}, {n})' if t else ''}")


def read_npz(path: Path, *, radius: float | None = None, radii: RadiiMap = None) -> Scene:
    """Read a ``.npz`` archive (see the module docstring)."""
    try:
        # our own handle: np.load(path) leaks its file when a truncated archive fails to open
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:
            if not isinstance(z, np.lib.npyio.NpzFile):
                raise ReadError(path, "not a .npz archive (a single array: use format='npy')")
            arrays = {k: z[k] for k in z.files}
    except ReadError:
        raise
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, KeyError, TypeError) as exc:
        raise ReadError(path, f"not a readable .npz archive: {exc}") from None
    key = next((k for k in _POS if k in arrays), None)
    if key is None:
        raise ReadError(path, f"no 'positions' array (arrays: {sorted(arrays)})")
    pos = arrays.pop(key)
    if pos.ndim not in (2, 3) or pos.shape[-1] != 3 or pos.shape[-2] == 0:
        raise ReadError(path, f"'{key}' must have shape (N, 3) or (T, N, 3), got {pos.shape}")
    if not (np.issubdtype(pos.dtype, np.number) and not np.issubdtype(pos.dtype, np.complexfloating)):
        raise ReadError(path, f"'{key}' is not a real numeric array (dtype {pos.dtype})")
    t = pos.shape[0] if pos.ndim == 3 else None
    n = pos.shape[-2]
    file_radii, rframes, rname = None, None, None
    for k, scale in [(k, 1.0) for k in _RADII] + [(k, 0.5) for k in _DIAM]:
        if k in arrays:
            a = arrays.pop(k)
            rframes = _frames_of(path, k, a, 0 if a.ndim == 0 else 1, t, n)
            file_radii, rname = a * scale if np.issubdtype(a.dtype, np.number) else a, k
            break
    types = arrays.pop("types", arrays.pop("type", None))
    tnames = arrays.pop("type_names", None)
    tframes = None if types is None else _frames_of(path, "types", types, 1, t, n)
    box = arrays.pop("box", None)
    bframes = None
    if box is not None:
        bframes = t if (t is not None and box.shape == (t, 2, 3)) else None
        if box.shape not in ((2, 3), (t, 2, 3)):
            raise ReadError(path, f"'box' must have shape (2, 3) (lo, hi) or (T, 2, 3), got {box.shape}")
    attrs: dict[str, tuple[np.ndarray, int | None]] = {}
    for k, a in arrays.items():
        if a.ndim >= 1 and (a.shape[0] == n or (t is not None and a.ndim >= 2 and a.shape[:2] == (t, n))) \
                and a.dtype.kind in "biuf":
            per = t is not None and a.ndim >= 2 and a.shape[:2] == (t, n)
            attrs[k] = (a, t if per else None)
    policy = RadiusPolicy(path, radius, radii)

    def load(f: int) -> Frame:
        p = pos[f] if t is not None else pos
        r = None if file_radii is None else (file_radii[f] if rframes else file_radii)
        ty, names = None, ("1",)
        if types is not None:
            ty = types[f] if tframes else types
            ty, names = _types(path, ty, tnames, f)
        r = policy.resolve(n, r, ty, names, frame=f)
        bx = None if box is None else (box[f] if bframes else box)
        at = {k: (a[f] if per else a) for k, (a, per) in attrs.items()}
        return make_frame(path, f if t is not None else None, positions=p, radii=r, types=ty,
                          type_names=names, attributes=at, box=bx)

    return lazy_scene(path, t or 1, load, {"format": "npz"})


def _types(path: Path, ty: np.ndarray, tnames: np.ndarray | None, f: int) -> tuple[np.ndarray, tuple[str, ...]]:
    if ty.dtype.kind in "US":
        return names_to_types(ty.astype(str))
    if ty.dtype.kind not in "iub":
        raise ReadError(path, f"'types' must be integers or strings, got dtype {ty.dtype}", frame=f)
    if tnames is not None:
        return ty.astype(np.int64), tuple(str(s) for s in np.asarray(tnames).reshape(-1))
    return ty.astype(np.int64), tuple(str(k + 1) for k in range(int(ty.max()) + 1 if ty.size else 1))


def read_npy(path: Path, *, radius: float | None = None, radii: RadiiMap = None) -> Scene:
    """Read a ``.npy`` positions array, (N, 3) or (T, N, 3), memory-mapped."""
    try:
        pos = np.load(path, mmap_mode="r", allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise ReadError(path, f"not a readable .npy array: {exc}") from None
    if pos.ndim not in (2, 3) or pos.shape[-1] != 3 or pos.shape[-2] == 0:
        raise ReadError(path, f"positions must have shape (N, 3) or (T, N, 3), got {pos.shape}")
    if pos.dtype.kind not in "iuf":
        raise ReadError(path, f"positions must be real numbers, got dtype {pos.dtype}")
    t = pos.shape[0] if pos.ndim == 3 else None
    policy = RadiusPolicy(path, radius, radii)

    def load(f: int) -> Frame:
        p = np.array(pos[f] if t is not None else pos)  # copies just this frame out of the map
        r = policy.resolve(len(p), None, None, ("1",), frame=f)
        return make_frame(path, f if t is not None else None, positions=p, radii=r)

    return lazy_scene(path, t or 1, load, {"format": "npy"})


def _sniff_npz(head: bytes) -> bool:
    return head.startswith(b"PK\x03\x04") and b".npy" in head[:512]


def _sniff_npy(head: bytes) -> bool:
    return head.startswith(b"\x93NUMPY")


register(Format("npz", (".npz",), read_npz, _sniff_npz, (), "NumPy archive"))
register(Format("npy", (".npy",), read_npy, _sniff_npy, (), "NumPy array (positions)"))
