"""The :class:`Store` object, :func:`create` and :func:`open`."""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import zarr

from ..scene import Frame, Scene
from . import _fs
from ._frames import read_frame, write_frame
from ._schema import (FRAMES, REPS, REQUIRED_FRAME_ARRAYS, STORE_VERSION, StoreError,
                      frame_key, luxel_version, now, to_json)

if TYPE_CHECKING:
    from .._plts import PLTs
    from ._bake import BakeWriter


class Store:
    """An open luxel store (a Zarr v3 directory store); made by :func:`create` or :func:`open`.

    Attributes
    ----------
    path : pathlib.Path
        The store directory.
    mode : str
        ``"r"`` (read-only) or ``"r+"`` (read and write).
    """

    def __init__(self, path: Path, mode: str, attrs: Mapping[str, Any]) -> None:
        self.path = path
        self.mode = mode
        self._attrs = dict(attrs)
        self._n_frames = int(attrs["n_frames"])
        self._scene: Scene | None = None

    # -- frames ----------------------------------------------------------------------------
    @property
    def n_frames(self) -> int:
        """Number of frames in the store."""
        return self._n_frames

    @property
    def attrs(self) -> dict[str, Any]:
        """A copy of the root attributes (store version, luxel version, created, source, ...)."""
        return dict(self._attrs)

    def _check_frame(self, frame: int) -> int:
        k = int(frame)
        if k < 0:
            k += self._n_frames
        if not 0 <= k < self._n_frames:
            raise StoreError(f"{self.path}: frame {frame} out of range: the store has "
                             f"{self._n_frames} frame(s)")
        return k

    def frame_dir(self, frame: int) -> Path:
        """Directory of frame group ``frame`` (for the bake and representation helpers)."""
        return self.path / FRAMES / frame_key(self._check_frame(frame))

    def where(self, frame: int) -> str:
        """``"PATH, frame K"``: how messages name a frame."""
        return f"{self.path}, frame {self._check_frame(frame)}"

    def group(self, frame: int, mode: str | None = None) -> zarr.Group:
        """The zarr group of frame ``frame``."""
        try:
            return zarr.open_group(self.frame_dir(frame), mode=mode or self.mode, zarr_format=3)
        except Exception as exc:
            raise StoreError(f"{self.where(frame)}: cannot open the frame group: {exc}") from None

    def frame_n(self, frame: int) -> int:
        """Number of particles in frame ``frame`` (read from its attributes; no array is loaded)."""
        try:
            return int(self.group(frame, "r").attrs["n"])
        except (KeyError, TypeError, ValueError):
            raise StoreError(f"{self.where(frame)}: frame has no particle count 'n' "
                             "(the store is damaged)") from None

    def _load(self, k: int) -> Frame:
        return read_frame(self.group(k, "r"), self.where(k))

    @property
    def scene(self) -> Scene:
        """The stored scene, lazy: frame ``k`` is read from the store when first used."""
        if self._scene is None:
            meta = dict(self._attrs.get("metadata") or {})
            self._scene = Scene.lazy(self._n_frames, self._load, source=str(self.path),
                                     metadata=meta)
        return self._scene

    def _writable(self, doing: str) -> None:
        if self.mode != "r+":
            raise StoreError(f"{self.path}: opened read-only; cannot {doing} "
                             "(open it with mode='r+')")

    # -- PLTs and representations (implemented in _bake and _reps) -------------------------
    def plts(self, frame: int = 0, *, allow_incomplete: bool = False, decode: bool = True
             ) -> "PLTs":
        """The baked textures of a frame, as :class:`luxel.PLTs` (the type ``luxel.bake``
        returns): ``.textures`` (N, res, res) float32 T values (uint8 texels decode to
        ``u8 / 255 * scale``), ``.params`` the bake's parameters, ``.frames`` ``(frame,)``.

        StoreError if the frame has no PLTs or its bake is incomplete; with
        ``allow_incomplete=True`` an incomplete bake is read too: textures of unfinished
        chunks are zero and ``.done`` is an (N,) bool mask of the particles whose chunk is
        finished. With ``decode=False`` ``.textures`` come in the stored dtype (uint8 codes:
        T = code * ``.scale`` / 255; or float16), a quarter of the float32 memory.
        (Until 0.4 the result also unpacks as the 0.2 tuple ``(textures, params[, done])``,
        with a DeprecationWarning.)
        """
        from ._bake import read_plts

        return read_plts(self, frame, allow_incomplete, decode)

    def plt_status(self, frame: int = 0) -> dict[str, Any] | None:
        """The PLT attributes of a frame plus ``chunks_done``, or None if it has no PLTs."""
        from ._bake import plt_status

        return plt_status(self, frame)

    def begin_bake(self, frame: int, params: Mapping[str, Any] | Any, n: int, res: int,
                   dtype: str = "uint8", scale: float = 1.0, chunk_size: int = 1024,
                   force: bool = False, prepass: bool = False) -> "BakeWriter":
        """Start or resume the bake of frame ``frame``; returns a :class:`BakeWriter`.

        See :func:`luxel.store._bake.begin_bake` for the rules (resume on equal parameters,
        StoreError on different ones unless ``force``; ``prepass``: keep a pre-pass).
        """
        from ._bake import begin_bake

        self._writable("bake")
        return begin_bake(self, frame, params, n=n, res=res, dtype=dtype, scale=scale,
                          chunk_size=chunk_size, force=force, prepass=prepass)

    def write_rep(self, frame: int, name: str, arrays: Mapping[str, np.ndarray],
                  params: Mapping[str, Any], metrics: Mapping[str, Any]) -> None:
        """Write representation ``name`` of frame ``frame``, atomically replacing an old one.

        ``arrays`` maps names to arrays of any shape (numeric or bool); ``params`` and
        ``metrics`` are JSON-like dicts (numpy scalars are converted).
        """
        from ._reps import write_rep

        self._writable("write a representation")
        write_rep(self, frame, name, arrays, params, metrics)

    def read_rep(self, frame: int, name: str) -> tuple[dict[str, np.ndarray], dict, dict]:
        """``(arrays, params, metrics)`` of representation ``name`` of frame ``frame``."""
        from ._reps import read_rep

        return read_rep(self, frame, name)

    def reps(self, frame: int = 0) -> list[str]:
        """Names of the representations stored for frame ``frame`` (sorted)."""
        from ._reps import rep_names

        return rep_names(self, frame)

    def info(self) -> dict[str, Any]:
        """A summary for ``luxel info STORE``: versions, frames, particles, PLTs, reps, bytes."""
        from ._reps import rep_summary

        frames = []
        for k in range(self._n_frames):
            d = self.frame_dir(k)
            frames.append({
                "frame": k,
                "n": self.frame_n(k),
                "plts": self.plt_status(k),
                "reps": rep_summary(self, k),
                "bytes": _fs.disk_usage(d),
            })
        complete = [f["frame"] for f in frames if f["plts"] and f["plts"]["complete"]]
        incomplete = [f["frame"] for f in frames if f["plts"] and not f["plts"]["complete"]]
        return {
            "path": str(self.path),
            "store_version": self._attrs.get("luxel_store_version"),
            "luxel_version": self._attrs.get("luxel_version"),
            "created": self._attrs.get("created"),
            "source": self._attrs.get("source", ""),
            "n_frames": self._n_frames,
            "particles": [f["n"] for f in frames],
            "plts_complete": complete,
            "plts_incomplete": incomplete,
            "frames": frames,
            "bytes": _fs.disk_usage(self.path),
        }

    def __repr__(self) -> str:
        return f"Store({str(self.path)!r}, mode={self.mode!r}, n_frames={self._n_frames})"


def _select(n: int, frames: int | slice | range | Iterable[int] | None) -> list[int]:
    if frames is None:
        return list(range(n))
    if isinstance(frames, slice):
        return list(range(*frames.indices(n)))
    if isinstance(frames, (int, np.integer)):
        frames = [int(frames)]
    out = []
    for k in frames:
        k = int(k)
        kk = k + n if k < 0 else k
        if not 0 <= kk < n:
            raise StoreError(f"frame {k} out of range: the scene has {n} frame(s)")
        out.append(kk)
    if not out:
        raise StoreError("no frames selected")
    return out


def create(path: str | os.PathLike[str], scene: Scene, *, overwrite: bool = False,
           frames: int | slice | range | Iterable[int] | None = None) -> Store:
    """Write ``scene`` (all frames, or those selected by ``frames``) as a new store at ``path``.

    Frames are written one at a time (a lazy scene is read frame by frame) into a sibling
    temporary directory, which is renamed to ``path`` at the end, so an interrupted create
    leaves no half-made store. Selected frames are renumbered 0, 1, ...; each frame group
    records its index in the scene as ``source_frame``.

    Raises StoreError if ``path`` exists and is not an empty directory, unless
    ``overwrite=True`` (which deletes what is there, baked textures included).
    Returns the new store, open in ``"r+"`` mode.
    """
    path = Path(path)
    if not isinstance(scene, Scene):
        raise StoreError(f"{path}: create needs a luxel.Scene, got {type(scene).__name__}")
    exists = path.exists() or path.is_symlink()
    if exists and not overwrite and (not path.is_dir() or any(path.iterdir())):
        raise StoreError(f"{path} already exists and is not empty; refusing to overwrite it "
                         "(pass overwrite=True, or choose another path)")
    sel = _select(len(scene), frames)
    tmp = path.with_name(f"{path.name}{_fs.TMP}{os.getpid()}")
    try:
        if tmp.exists():
            shutil.rmtree(tmp)
        root = zarr.open_group(tmp, mode="w", zarr_format=3)
        root.attrs.update({
            "luxel_store_version": STORE_VERSION,
            "luxel_version": luxel_version(),
            "created": now(),
            "n_frames": len(sel),
            "source": scene.source,
            "metadata": to_json(dict(scene.metadata), "scene metadata"),
        })
        fg = root.create_group(FRAMES)
        for j, k in enumerate(sel):
            write_frame(fg.create_group(frame_key(j)), scene[k], source_frame=k)
        if exists:
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)
            else:
                path.unlink()
        os.rename(tmp, path)
    except OSError as exc:
        _fs.remove_failed(tmp)
        raise _fs.os_error(path, exc, "writing the store") from None
    except BaseException:
        _fs.remove_failed(tmp)
        raise
    return open(path, "r+")


def open(path: str | os.PathLike[str], mode: str = "r") -> Store:  # noqa: A001 - luxel.store.open
    """Open the luxel store at ``path`` in mode ``"r"`` (read-only) or ``"r+"``.

    Checks that ``path`` is a Zarr v3 group written by luxel with a store version this luxel
    can read, and that every frame has its required arrays. In ``"r+"`` mode, leftovers of
    writers that crashed (temporary directories of dead processes, zarr ``*.partial`` files,
    a representation swap cut between its two renames) are cleaned up.

    Raises StoreError (naming the path, and the frame where one is at fault) otherwise.
    """
    if mode not in ("r", "r+"):
        raise StoreError(f"{path}: mode must be 'r' or 'r+', got {mode!r}")
    p = Path(path)
    if not p.exists():
        raise StoreError(f"{p}: no such store")
    if not p.is_dir() or not (p / "zarr.json").is_file():
        if p.is_dir() and (p / ".zgroup").exists():
            raise StoreError(f"{p}: a Zarr v2 store, not a luxel store (luxel writes Zarr v3)")
        raise StoreError(f"{p}: not a zarr store (no zarr.json)")
    try:
        meta = json.loads((p / "zarr.json").read_text())
    except (OSError, ValueError) as exc:
        raise StoreError(f"{p}: zarr.json is unreadable or corrupt: {exc}") from None
    if not isinstance(meta, dict) or meta.get("zarr_format") != 3 or meta.get("node_type") != "group":
        raise StoreError(f"{p}: not a Zarr v3 group")
    attrs = meta.get("attributes") or {}
    version = attrs.get("luxel_store_version")
    if version is None:
        raise StoreError(f"{p}: a zarr store but not a luxel store (no luxel_store_version attribute)")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise StoreError(f"{p}: invalid luxel_store_version {version!r} (the store is damaged)")
    if version > STORE_VERSION:
        raise StoreError(
            f"{p}: written by a newer luxel ({attrs.get('luxel_version', 'unknown version')}) "
            f"with store version {version}; this luxel ({luxel_version()}) reads store "
            f"versions up to {STORE_VERSION}: upgrade luxel to read it"
        )
    # (Migrations from older store versions go here once there is more than one.)
    nf = attrs.get("n_frames")
    if not isinstance(nf, int) or isinstance(nf, bool) or nf < 1:
        raise StoreError(f"{p}: invalid n_frames {nf!r} (the store is damaged)")
    for k in range(nf):
        d = p / FRAMES / frame_key(k)
        if not (d / "zarr.json").is_file():
            raise StoreError(f"{p}, frame {k}: frame group {FRAMES}/{frame_key(k)} is missing "
                             "(the store is damaged)")
        for name in REQUIRED_FRAME_ARRAYS:
            if not (d / name / "zarr.json").is_file():
                raise StoreError(f"{p}, frame {k}: required array {name!r} is missing "
                                 "(the store is damaged)")
    store = Store(p, mode, attrs)
    if mode == "r+":
        try:
            for k in range(nf):
                d = p / FRAMES / frame_key(k)
                _fs.recover(d)
                _fs.recover(d / REPS)
            _fs.remove_partials(p)
        except OSError as exc:
            raise _fs.os_error(p, exc, "cleaning up after a crashed writer") from None
    return store
