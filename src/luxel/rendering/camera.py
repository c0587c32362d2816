"""Pinhole camera with the conventions of DESIGN.md.

World is right-handed, z up. ``eye`` looks at ``target``; ``up`` fixes the roll; ``fov_y``
is the vertical field of view in degrees; the image is ``width`` x ``height`` pixels with
pixel (0, 0) at the top-left. The ray through pixel (row i, column j) passes through the
pixel centre (i + 0.5, j + 0.5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from ..errors import CameraError
from ..scene import Frame, Scene


def _vec3(v: npt.ArrayLike, name: str) -> tuple[float, float, float]:
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if a.shape != (3,) or not np.isfinite(a).all():
        raise CameraError(f"{name} must be 3 finite numbers, got {v!r}")
    return float(a[0]), float(a[1]), float(a[2])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of two (3,) float64 vectors: np.cross's formula, without its ~50 us of array
    bookkeeping (twice per rendered frame)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


@dataclass(frozen=True)
class Camera:
    """A pinhole camera (frozen; use :meth:`replace` to derive variants).

    Parameters
    ----------
    eye, target, up : 3 floats, world units
    fov_y : float, degrees, vertical field of view (0 < fov_y < 180)
    width, height : int, pixels
    """

    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fov_y: float = 30.0
    width: int = 800
    height: int = 600

    def __post_init__(self) -> None:
        object.__setattr__(self, "eye", _vec3(self.eye, "eye"))
        object.__setattr__(self, "target", _vec3(self.target, "target"))
        object.__setattr__(self, "up", _vec3(self.up, "up"))
        if not 0.0 < float(self.fov_y) < 180.0:
            raise CameraError(f"fov_y must be in (0, 180) degrees, got {self.fov_y}")
        object.__setattr__(self, "fov_y", float(self.fov_y))
        for name in ("width", "height"):
            v = getattr(self, name)
            if int(v) != v or int(v) < 1 or int(v) > 32768:
                raise CameraError(f"{name} must be an integer in [1, 32768], got {v}")
            object.__setattr__(self, name, int(v))
        self.basis()  # validates eye != target and up not parallel to the view

    def replace(self, **changes: object) -> "Camera":
        """A copy with some fields changed."""
        return replace(self, **changes)

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(forward, right, up) orthonormal world-space vectors, each (3,) float64."""
        eye = np.array(self.eye)
        fwd = np.array(self.target) - eye
        n = np.linalg.norm(fwd)
        if n == 0:
            raise CameraError("eye and target coincide")
        fwd /= n
        right = _cross(fwd, np.array(self.up, np.float64))
        rn = np.linalg.norm(right)
        if rn < 1e-9 * max(np.linalg.norm(self.up), 1e-300):
            raise CameraError(f"up {self.up} is parallel to the view direction")
        right /= rn
        up = _cross(right, fwd)
        return fwd, right, up

    @property
    def aspect(self) -> float:
        """width / height."""
        return self.width / self.height

    def raster(self) -> np.ndarray:
        """(12,) float64: eye, forward, right*sx, up*sy packed for the kernels.

        The direction through pixel (i, j) is ``forward + right*sx*u + up*sy*v`` with
        ``u = 2 (j + 0.5) / W - 1`` and ``v = 1 - 2 (i + 0.5) / H``.
        """
        fwd, right, up = self.basis()
        sy = math.tan(math.radians(self.fov_y) / 2.0)
        sx = sy * self.aspect
        return np.concatenate([np.array(self.eye), fwd, right * sx, up * sy])

    def rays(self) -> tuple[np.ndarray, np.ndarray]:
        """Origins (H, W, 3) and unit directions (H, W, 3) of the pixel-centre rays (float64)."""
        fwd, right, up = self.basis()
        sy = math.tan(math.radians(self.fov_y) / 2.0)
        sx = sy * self.aspect
        j = (np.arange(self.width) + 0.5) / self.width * 2.0 - 1.0
        i = 1.0 - (np.arange(self.height) + 0.5) / self.height * 2.0
        d = (fwd[None, None, :] + right[None, None, :] * (sx * j)[None, :, None]
             + up[None, None, :] * (sy * i)[:, None, None])
        d /= np.linalg.norm(d, axis=2, keepdims=True)
        o = np.broadcast_to(np.array(self.eye), d.shape).copy()
        return o, d

    def project(self, points: npt.ArrayLike) -> np.ndarray:
        """(M, 3) world points -> (M, 3): column x, row y (pixels, continuous) and depth along forward."""
        p = np.asarray(points, np.float64).reshape(-1, 3) - np.array(self.eye)
        fwd, right, up = self.basis()
        z = p @ fwd
        sy = math.tan(math.radians(self.fov_y) / 2.0)
        sx = sy * self.aspect
        u = (p @ right) / (z * sx)
        v = (p @ up) / (z * sy)
        return np.stack([(u + 1) * 0.5 * self.width, (1 - v) * 0.5 * self.height, z], axis=1)

    @classmethod
    def fit(cls, scene: Scene | Frame, direction: npt.ArrayLike = (-1.0, 1.3, -0.9),
            up: npt.ArrayLike = (0.0, 0.0, 1.0), fov_y: float = 30.0,
            width: int = 800, height: int = 600, margin: float = 1.05,
            frame: int = 0) -> "Camera":
        """A camera looking along ``direction`` (eye -> target) that frames the whole scene.

        The target is the centre of the bounding box of the spheres; the eye is placed back
        along ``-direction`` far enough that the scene's bounding sphere (times ``margin``)
        fits the narrower of the two fields of view.
        """
        f = scene[frame] if isinstance(scene, Scene) else scene
        lo, hi = f.bounds()
        centre = 0.5 * (lo + hi)
        p = f.positions.astype(np.float64)
        radius = float(np.max(np.linalg.norm(p - centre, axis=1) + f.radii))
        d = np.asarray(_vec3(direction, "direction"))
        if np.linalg.norm(d) == 0:
            raise CameraError("direction must be non-zero")
        d /= np.linalg.norm(d)
        half_y = math.radians(fov_y) / 2.0
        half_x = math.atan(math.tan(half_y) * width / height)
        dist = radius * margin / math.sin(min(half_x, half_y))
        up3 = np.asarray(_vec3(up, "up"))
        if np.linalg.norm(np.cross(d, up3)) < 1e-9:
            up3 = np.array([0.0, 1.0, 0.0]) if abs(d[2]) > 0.9 else np.array([0.0, 0.0, 1.0])
        return cls(tuple(centre - d * dist), tuple(centre), tuple(up3), fov_y, width, height)

    def orbit(self, n: int, axis: npt.ArrayLike | None = None, degrees: float = 360.0) -> list["Camera"]:
        """``n`` cameras rotating the eye about ``axis`` (default: ``up``) through the target.

        Camera k is rotated by ``k * degrees / n``; the first is this camera.
        """
        ax = np.asarray(self.up if axis is None else _vec3(axis, "axis"), np.float64)
        ax /= np.linalg.norm(ax)
        t = np.array(self.target)
        e = np.array(self.eye) - t
        out = []
        for k in range(int(n)):
            a = math.radians(degrees * k / n)
            c, s = math.cos(a), math.sin(a)
            # Rodrigues' rotation formula.
            rot = e * c + np.cross(ax, e) * s + ax * np.dot(ax, e) * (1 - c)
            out.append(self.replace(eye=tuple(t + rot)))
        return out
