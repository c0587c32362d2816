"""Rendering sequences: background prefetch of the next frame's data, an atomic movie
writer, and cheap checks of a camera against a frame before anything is rendered.

* :func:`prefetch` hands out loaded data frame by frame while a background thread loads the
  next distinct frame (scene, acceleration structure, textures), so reading and decoding
  overlap with rendering.
* :class:`MovieWriter` encodes 8-bit frames to H.264 (imageio-ffmpeg) into a temporary file
  beside the target and renames it into place only when the movie is complete; an error or
  Ctrl-C deletes the temporary file, so a movie file is whole or absent (an older file of
  the same name is left as it was).
* :func:`eye_inside` and :func:`particles_in_view` check a camera against a frame in NumPy
  (no kernels), so a bad camera is refused before anything is rendered or written.
"""

from __future__ import annotations

import math
import os
import threading
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Generic, TypeVar

import numpy as np

from ..errors import RenderError
from ..scene import Frame
from .camera import Camera

__all__ = ["MovieWriter", "eye_inside", "particles_in_view", "prefetch"]

K = TypeVar("K")
T = TypeVar("T")


class _Background(Generic[T]):
    """``fn(*args)`` on a daemon thread; :meth:`result` waits and returns or re-raises.

    A daemon thread (not a ThreadPoolExecutor, whose workers are joined at exit) so that
    Ctrl-C ends the program at once instead of waiting for a frame that will not be used.
    """

    def __init__(self, fn: Callable[..., T], *args: object, threads: int | None = None) -> None:
        self._value: T | None = None
        self._error: BaseException | None = None

        def work() -> None:
            try:
                if threads is not None:
                    # numba's thread count is per thread: the loader must be told too.
                    from ..config import set_threads

                    set_threads(threads)
                self._value = fn(*args)
            except BaseException as exc:  # re-raised in the consumer's thread
                self._error = exc

        self._thread = threading.Thread(target=work, name="luxel-prefetch", daemon=True)
        self._thread.start()

    def result(self) -> T:
        self._thread.join()
        if self._error is not None:
            raise self._error
        return self._value  # type: ignore[return-value]


def prefetch(keys: Iterable[K], load: Callable[[K], T], *, threads: int | None = None,
             background: bool = True) -> Iterator[tuple[K, T]]:
    """Yield ``(key, load(key))`` for each key, loading the next distinct key in the
    background while the caller works on the current one.

    Consecutive equal keys (an orbit around one frame) reuse one load. At most two loaded
    values are alive at a time. ``threads`` is the numba thread count of the loader thread;
    ``background=False`` loads in the caller's thread (for tests and debugging). An error of
    ``load`` is raised when its key is reached, not earlier.
    """
    ks = list(keys)
    # The distinct runs of keys, in order: what needs loading.
    runs = [k for n, k in enumerate(ks) if n == 0 or k != ks[n - 1]]

    def start(r: int) -> _Background[T] | None:
        if r >= len(runs) or not background:
            return None
        return _Background(load, runs[r], threads=threads)

    pending = start(0)
    r = -1
    value: T | None = None
    for n, k in enumerate(ks):
        if n == 0 or k != ks[n - 1]:
            r += 1
            value = pending.result() if pending is not None else load(k)
            pending = start(r + 1)
        yield k, value  # type: ignore[misc]


class MovieWriter:
    """Write (H, W, 3) uint8 sRGB frames to an H.264 movie, atomically.

    Use as a context manager: frames go to a temporary file ``.NAME.<pid>.partial.SUFFIX``
    beside ``path``; leaving the block normally finishes the encoding and renames it to
    ``path``; leaving it by an exception (KeyboardInterrupt included) stops ffmpeg and
    deletes the temporary file.

    Parameters
    ----------
    path : the movie (.mp4, .mov, .mkv; the container follows the suffix)
    fps : frames per second
    crf : x264 constant rate factor (0 lossless .. 51; 18 is visually lossless)

    An odd width or height is padded by repeating the last column/row: H.264's 4:2:0
    chroma needs even sizes.
    """

    def __init__(self, path: str | os.PathLike[str], fps: float = 30.0, crf: int = 18) -> None:
        self.path = Path(path)
        if not (math.isfinite(fps) and fps > 0):
            raise ValueError(f"fps must be positive, got {fps}")
        self.fps = float(fps)
        self.crf = int(crf)
        self.frames = 0
        self._tmp = self.path.with_name(f".{self.path.stem}.{os.getpid()}.partial{self.path.suffix}")
        self._gen = None
        self._size: tuple[int, int] | None = None

    def __enter__(self) -> "MovieWriter":
        self.path.parent.mkdir(parents=True, exist_ok=True)
        return self

    def write(self, frame: np.ndarray) -> None:
        """Append one (H, W, 3) uint8 frame; every frame must have the first one's size."""
        f = np.asarray(frame)
        if f.ndim != 3 or f.shape[2] != 3 or f.dtype != np.uint8:
            raise ValueError(f"movie frames must be (H, W, 3) uint8, got {f.shape} {f.dtype}")
        h, w = f.shape[:2]
        if h % 2 or w % 2:
            f = np.pad(f, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")
        if self._gen is None:
            try:
                import imageio_ffmpeg
            except ImportError:
                raise RenderError("writing a movie needs the optional package imageio-ffmpeg "
                                  "(an ffmpeg inside the wheel); install it with: pip install "
                                  "'luxel[movie]'") from None

            self._size = (f.shape[1], f.shape[0])
            self._gen = imageio_ffmpeg.write_frames(
                str(self._tmp), self._size, fps=self.fps, codec="libx264", quality=None,
                macro_block_size=1, pix_fmt_in="rgb24", pix_fmt_out="yuv420p",
                output_params=["-crf", str(self.crf), "-movflags", "+faststart"])
            self._gen.send(None)
        elif (f.shape[1], f.shape[0]) != self._size:
            raise ValueError(f"movie frame {self.frames} is {w}x{h}, the first was "
                             f"{self._size[0]}x{self._size[1]}")  # type: ignore[index]
        self._gen.send(np.ascontiguousarray(f))
        self.frames += 1

    def close(self) -> Path:
        """Finish the encoding and move the movie into place; returns its path."""
        if self._gen is None:
            raise ValueError(f"{self.path}: no frame was written")
        gen, self._gen = self._gen, None
        gen.close()  # waits for ffmpeg to finish the file
        os.replace(self._tmp, self.path)
        return self.path

    def abort(self) -> None:
        """Stop ffmpeg at once and delete the temporary file (``path`` is not touched)."""
        gen, self._gen = self._gen, None
        if gen is not None:
            try:
                # A BaseException makes imageio-ffmpeg kill ffmpeg instead of waiting for it.
                gen.throw(_Abort())
            except (_Abort, StopIteration, OSError):
                pass
        self._tmp.unlink(missing_ok=True)

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            try:
                self.close()
            except BaseException:
                self.abort()
                raise
        else:
            self.abort()


class _Abort(BaseException):
    pass


def _rel(frame: Frame, camera: Camera) -> np.ndarray:
    return frame.positions.astype(np.float64) - np.asarray(camera.eye)


def eye_inside(frame: Frame, camera: Camera) -> int:
    """Index of a particle of ``frame`` that contains the camera's eye, or -1."""
    d = _rel(frame, camera)
    inside = np.einsum("ij,ij->i", d, d) < frame.radii.astype(np.float64) ** 2
    return int(np.argmax(inside)) if inside.any() else -1


def particles_in_view(frame: Frame, camera: Camera) -> int:
    """How many spheres of ``frame`` meet the camera's viewing frustum (in front of the eye).

    Each sphere is tested against the four side planes and the eye plane; the test is
    conservative (a sphere near a frustum corner may count without being visible), so 0
    means for certain that the image shows only background.
    """
    d = _rel(frame, camera)
    r = frame.radii.astype(np.float64)
    fwd, right, up = camera.basis()
    sy = math.tan(math.radians(camera.fov_y) / 2.0)
    sx = sy * camera.aspect
    z, x, y = d @ fwd, d @ right, d @ up
    ok = z > -r
    # Inward unit normals of the side planes are (s*fwd -+ axis) / sqrt(1 + s^2).
    for s, a in ((sx, x), (sy, y)):
        c = math.sqrt(1.0 + s * s)
        ok &= (s * z - a) / c >= -r
        ok &= (s * z + a) / c >= -r
    return int(np.count_nonzero(ok))
