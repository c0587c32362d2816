"""`Frame` and `Scene`: validated, immutable particle data.

A :class:`Frame` is one time step: sphere centres, radii, types and named per-particle
attributes. A :class:`Scene` is a sequence of frames; frames may be held in memory or
loaded on demand by a reader (so that opening a 100-frame dump to look at one frame does
not parse all of it).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Iterator, Mapping, Sequence
from threading import Lock
from types import MappingProxyType
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import LuxelError, SceneError


def _frozen(a: np.ndarray, owned: bool = False) -> np.ndarray:
    """Return ``a`` marked read-only; copied first unless we created it (never freeze a caller's array)."""
    if not owned:
        a = np.array(a, copy=True, order="C")
    a.flags.writeable = False
    return a


def _first_bad(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask.reshape(mask.shape[0], -1).any(axis=1))[0])


class Frame:
    """One time step of a particle data set.

    Parameters
    ----------
    positions : array_like, (N, 3)
        Sphere centres in world units. Stored as C-contiguous float32.
    radii : float or array_like, (N,)
        Sphere radii in world units (> 0). A scalar broadcasts to every particle.
    types : array_like of int, (N,), optional
        Type index of each particle into ``type_names``. Default: all type 0.
    type_names : sequence of str, optional
        Name of each type (``type_names[k]`` is the name of type ``k``).
        Default: ``"1"``, ``"2"``, ... for the type indices present.
    attributes : mapping of str to array_like, optional
        Named per-particle arrays with first dimension N (for example ``"velocity"`` (N, 3)
        or ``"charge"`` (N,)). Used to colour particles.
    box : array_like, (2, 3), optional
        Lower and upper corner of the simulation box, if the file has one.
    where : str, optional
        Where the data came from (file and frame), used in error messages.

    Raises
    ------
    luxel.errors.SceneError
        For an empty frame, NaN/inf positions, non-positive or non-finite radii, or arrays
        whose lengths do not match.
    """

    __slots__ = ("_positions", "_radii", "_types", "_type_names", "_attributes", "_box", "_where",
                 "__weakref__")

    def __init__(
        self,
        positions: npt.ArrayLike,
        radii: float | npt.ArrayLike = 1.0,
        types: npt.ArrayLike | None = None,
        type_names: Sequence[str] | None = None,
        attributes: Mapping[str, npt.ArrayLike] | None = None,
        box: npt.ArrayLike | None = None,
        where: str = "",
    ) -> None:
        at = f" ({where})" if where else ""
        try:
            pos = np.asarray(positions, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise SceneError(f"positions are not numeric{at}: {exc}") from None
        if pos.ndim != 2 or pos.shape[1] != 3:
            raise SceneError(f"positions must have shape (N, 3), got {pos.shape}{at}")
        n = pos.shape[0]
        if n == 0:
            raise SceneError(f"frame is empty (no particles){at}")
        bad = ~np.isfinite(pos)
        if bad.any():
            i = _first_bad(bad)
            raise SceneError(f"position of particle {i} is not finite: {pos[i].tolist()}{at}")
        if np.abs(pos).max() > 1e30:
            raise SceneError(f"positions exceed float32 range (|x| > 1e30){at}")
        pos32 = np.ascontiguousarray(pos, dtype=np.float32)

        try:
            r = np.asarray(radii, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise SceneError(f"radii are not numeric{at}: {exc}") from None
        if r.ndim == 0:
            r = np.full(n, float(r))
        if r.shape != (n,):
            raise SceneError(f"radii must be a scalar or have shape ({n},), got {r.shape}{at}")
        badr = ~(np.isfinite(r) & (r > 0))
        if badr.any():
            i = int(np.flatnonzero(badr)[0])
            raise SceneError(f"radius of particle {i} must be positive and finite, got {r[i]}{at}")
        r32 = np.ascontiguousarray(r, dtype=np.float32)

        if types is None:
            t = np.zeros(n, dtype=np.int32)
        else:
            t0 = np.asarray(types)
            if t0.shape != (n,):
                raise SceneError(f"types must have shape ({n},), got {t0.shape}{at}")
            if not np.issubdtype(t0.dtype, np.integer):
                raise SceneError(f"types must be integers (use type_names for names){at}")
            if t0.min() < 0:
                raise SceneError(f"types must be >= 0, got {int(t0.min())}{at}")
            t = np.ascontiguousarray(t0, dtype=np.int32)
        ntypes = int(t.max()) + 1
        if type_names is None:
            names = tuple(str(k + 1) for k in range(ntypes))
        else:
            names = tuple(str(s) for s in type_names)
            if len(names) < ntypes:
                raise SceneError(
                    f"type index {ntypes - 1} has no name (only {len(names)} type_names){at}"
                )

        attrs: dict[str, np.ndarray] = {}
        for key, value in (attributes or {}).items():
            try:
                arr = np.asarray(value)
            except (TypeError, ValueError) as exc:
                raise SceneError(f"attribute {key!r} is not an array{at}: {exc}") from None
            if arr.ndim == 0 or arr.shape[0] != n:
                raise SceneError(
                    f"attribute {key!r} must have first dimension {n}, got shape {arr.shape}{at}"
                )
            attrs[str(key)] = _frozen(arr)

        bx = None
        if box is not None:
            bx = np.asarray(box, dtype=np.float64)
            if bx.shape != (2, 3) or not np.isfinite(bx).all():
                raise SceneError(f"box must be finite with shape (2, 3) (lo, hi){at}")
            bx = _frozen(bx, owned=bx is not box)

        self._positions = _frozen(pos32, owned=pos32 is not positions)
        self._radii = _frozen(r32, owned=r32 is not radii)
        self._types = _frozen(t)
        self._type_names = names
        self._attributes = MappingProxyType(attrs)
        self._box = bx
        self._where = where

    # -- read-only views -------------------------------------------------------------------
    @property
    def positions(self) -> npt.NDArray[np.float32]:
        """(N, 3) float32 sphere centres (read-only)."""
        return self._positions

    @property
    def radii(self) -> npt.NDArray[np.float32]:
        """(N,) float32 sphere radii (read-only)."""
        return self._radii

    @property
    def types(self) -> npt.NDArray[np.int32]:
        """(N,) int32 type index of each particle (read-only)."""
        return self._types

    @property
    def type_names(self) -> tuple[str, ...]:
        """Name of each type index."""
        return self._type_names

    @property
    def attributes(self) -> Mapping[str, np.ndarray]:
        """Read-only mapping of attribute name to (N, ...) array."""
        return self._attributes

    @property
    def box(self) -> np.ndarray | None:
        """(2, 3) float64 simulation box (lo, hi), or None."""
        return self._box

    @property
    def where(self) -> str:
        """Where this frame came from (for messages)."""
        return self._where

    def __len__(self) -> int:
        return int(self._positions.shape[0])

    @property
    def n(self) -> int:
        """Number of particles."""
        return len(self)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi): (3,) float64 corners of the box enclosing every sphere (centre +- radius)."""
        p = self._positions.astype(np.float64)
        r = self._radii.astype(np.float64)[:, None]
        return (p - r).min(axis=0), (p + r).max(axis=0)

    def __repr__(self) -> str:
        return (
            f"Frame(n={len(self)}, radii=[{self._radii.min():g}, {self._radii.max():g}], "
            f"types={len(self._type_names)}, attributes={list(self._attributes)})"
        )


FrameLoader = Callable[[int], Frame]


class Scene(Sequence[Frame]):
    """A sequence of :class:`Frame` objects (time steps); immutable.

    ``Scene(frames)`` holds frames in memory; ``Scene.lazy(n, loader)`` loads frame ``k``
    by calling ``loader(k)`` when first asked for, keeping the most recent few.
    A single frame may be passed directly: ``Scene(Frame(...))``, and ``Scene.from_arrays``
    builds a one-frame scene from arrays.

    ``len(scene)`` is the number of frames; ``scene[k]`` is frame ``k`` (negative indices
    count from the end). Frames may have different particle counts.
    """

    def __init__(
        self,
        frames: Frame | Sequence[Frame],
        *,
        source: str = "",
        metadata: Mapping[str, Any] | None = None,
    ) -> None:
        if isinstance(frames, Frame):
            frames = [frames]
        frames = list(frames)
        if not frames:
            raise SceneError(f"a scene needs at least one frame{' (' + source + ')' if source else ''}")
        for k, f in enumerate(frames):
            if not isinstance(f, Frame):
                raise SceneError(f"frame {k} is a {type(f).__name__}, not a luxel.Frame")
        self._frames: tuple[Frame, ...] | None = tuple(frames)
        self._n = len(frames)
        self._loader: FrameLoader | None = None
        self._cache: OrderedDict[int, Frame] = OrderedDict()
        self._lock = Lock()
        self._cache_size = 0
        self.source = source
        self.metadata: Mapping[str, Any] = MappingProxyType(dict(metadata or {}))

    @classmethod
    def lazy(
        cls,
        n_frames: int,
        loader: FrameLoader,
        *,
        source: str = "",
        metadata: Mapping[str, Any] | None = None,
        cache_size: int = 2,
    ) -> "Scene":
        """A scene of ``n_frames`` frames where frame ``k`` is ``loader(k)``, loaded on demand.

        The loader must raise :class:`luxel.errors.ReadError` or
        :class:`luxel.errors.SceneError` for bad data; the ``cache_size`` most recently used
        frames are kept.
        """
        if n_frames < 1:
            raise SceneError(f"a scene needs at least one frame{' (' + source + ')' if source else ''}")
        self = cls.__new__(cls)
        self._frames = None
        self._n = int(n_frames)
        self._loader = loader
        self._cache = OrderedDict()
        self._lock = Lock()
        self._cache_size = max(1, int(cache_size))
        self.source = source
        self.metadata = MappingProxyType(dict(metadata or {}))
        return self

    @classmethod
    def from_arrays(
        cls,
        positions: npt.ArrayLike,
        radii: float | npt.ArrayLike = 1.0,
        **kwargs: Any,
    ) -> "Scene":
        """One-frame scene; keyword arguments go to :class:`Frame`."""
        return cls([Frame(positions, radii, **kwargs)])

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, k: int) -> Frame:  # type: ignore[override]
        if isinstance(k, slice):
            return Scene([self[i] for i in range(*k.indices(self._n))], source=self.source)  # type: ignore[return-value]
        k = int(k)
        if k < 0:
            k += self._n
        if not 0 <= k < self._n:
            raise IndexError(f"frame {k} out of range: the scene has {self._n} frame(s)")
        if self._frames is not None:
            return self._frames[k]
        with self._lock:
            f = self._cache.get(k)
            if f is not None:
                self._cache.move_to_end(k)
                return f
        assert self._loader is not None
        try:
            f = self._loader(k)
        except LuxelError:
            raise
        if not isinstance(f, Frame):
            raise SceneError(f"loader returned {type(f).__name__} for frame {k}, not a Frame")
        with self._lock:
            self._cache[k] = f
            while len(self._cache) > self._cache_size:
                self._cache.popitem(last=False)
        return f

    def __iter__(self) -> Iterator[Frame]:
        for k in range(self._n):
            yield self[k]

    @property
    def is_lazy(self) -> bool:
        """True when frames are loaded on demand."""
        return self._frames is None

    def __repr__(self) -> str:
        src = f", source={self.source!r}" if self.source else ""
        if self._frames is not None:
            return f"Scene({self._n} frame(s), n={len(self._frames[0])}{src})"
        return f"Scene({self._n} frame(s), lazy{src})"
