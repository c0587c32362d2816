"""Camera paths from keyframes: a small JSON file, interpolated to one camera per image.

File format (``luxel render ... --camera-path path.json``)::

    {
      "fps": 30,                        optional, default 30: converts "t" to frames
      "interpolation": "smooth",        optional: "smooth" (default) or "linear"
      "keyframes": [
        {"frame": 0,  "eye": [60, -50, 40], "target": [0, 0, 0], "up": [0, 0, 1], "fov": 30},
        {"t": 2.0,    "eye": [0, -80, 40]},
        {"frame": 99, "eye": [-60, -50, 40], "fov": 20}
      ]
    }

A bare list of keyframes is accepted too. Each keyframe has a time, given as ``frame`` (the
index of the image in the output sequence, 0-based; fractional allowed) or ``t`` (seconds,
``frame = t * fps``), strictly increasing along the list; ``eye`` (3 numbers, world units,
required); and optionally ``target``, ``up`` and ``fov`` (vertical field of view in degrees),
each inherited from the previous keyframe when missing (for the first: the scene's centre
or the command's ``--target``, ``--up`` (default 0,0,1) and ``--fov`` (default 30)).

Interpolation between keyframes, per component of eye, target, up and fov:

* ``smooth``: the cubic Hermite spline through the keyframes with Catmull-Rom tangents for
  uneven spacing, m_k = (p_{k+1} - p_{k-1}) / (t_{k+1} - t_{k-1}) (one-sided at the ends), so
  position and velocity are continuous;
* ``linear``: piecewise linear.

Both pass through every keyframe exactly. ``up`` is re-normalised after interpolation. Before
the first keyframe and after the last the camera holds still; the path's length is the last
keyframe's frame + 1 (rounded down).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ..errors import CameraError, ReadError
from .camera import Camera

__all__ = ["CameraPath", "Keyframe", "load_camera_path"]

INTERPOLATIONS = ("smooth", "linear")


@dataclass(frozen=True)
class Keyframe:
    """A camera at a time on the path: ``frame`` (output image index, float), ``eye``,
    ``target``, ``up`` (3 floats each, world units), ``fov`` (vertical, degrees)."""

    frame: float
    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fov: float = 30.0


@dataclass(frozen=True)
class CameraPath:
    """Keyframes (strictly increasing ``frame``) and how to interpolate between them."""

    keyframes: tuple[Keyframe, ...]
    interpolation: str = "smooth"

    def __post_init__(self) -> None:
        if not self.keyframes:
            raise CameraError("a camera path needs at least one keyframe")
        if self.interpolation not in INTERPOLATIONS:
            raise CameraError(f"interpolation must be one of {', '.join(INTERPOLATIONS)}, "
                              f"got {self.interpolation!r}")
        t = [k.frame for k in self.keyframes]
        if any(not math.isfinite(x) for x in t) or any(b <= a for a, b in zip(t, t[1:])):
            raise CameraError(f"keyframe times must be finite and strictly increasing, got {t}")

    @property
    def n_frames(self) -> int:
        """Number of images the path spans: frames 0 .. floor(last keyframe's frame)."""
        return int(math.floor(self.keyframes[-1].frame)) + 1

    def _values(self) -> np.ndarray:
        # (K, 10): eye, target, up, fov per keyframe, interpolated component-wise.
        return np.array([[*k.eye, *k.target, *k.up, k.fov] for k in self.keyframes], np.float64)

    def at(self, frame: float | npt.ArrayLike) -> np.ndarray:
        """Interpolated (M, 10) rows (eye, target, up (not normalised), fov) at ``frame``(s)."""
        s = np.atleast_1d(np.asarray(frame, np.float64))
        t = np.array([k.frame for k in self.keyframes])
        p = self._values()
        if len(t) == 1:
            return np.repeat(p, len(s), axis=0)
        s = np.clip(s, t[0], t[-1])  # hold still outside the keyframes
        i = np.clip(np.searchsorted(t, s, side="right") - 1, 0, len(t) - 2)
        h = t[i + 1] - t[i]
        u = ((s - t[i]) / h)[:, None]
        if self.interpolation == "linear":
            return p[i] * (1 - u) + p[i + 1] * u
        # Catmull-Rom tangents for non-uniform knots; one-sided differences at the ends.
        m = np.empty_like(p)
        m[1:-1] = (p[2:] - p[:-2]) / (t[2:] - t[:-2])[:, None]
        m[0] = (p[1] - p[0]) / (t[1] - t[0])
        m[-1] = (p[-1] - p[-2]) / (t[-1] - t[-2])
        u2, u3 = u * u, u * u * u
        h00, h10 = 2 * u3 - 3 * u2 + 1, u3 - 2 * u2 + u
        h01, h11 = -2 * u3 + 3 * u2, u3 - u2
        hh = h[:, None]
        return h00 * p[i] + h10 * hh * m[i] + h01 * p[i + 1] + h11 * hh * m[i + 1]

    def camera(self, frame: float, width: int, height: int) -> Camera:
        """The camera at output image ``frame`` (width x height pixels)."""
        return self.cameras([frame], width, height)[0]

    def cameras(self, frames: npt.ArrayLike, width: int, height: int) -> list[Camera]:
        """Cameras at each of ``frames`` (output image indices)."""
        out = []
        fr = np.atleast_1d(np.asarray(frames, np.float64))
        for f, row in zip(fr, self.at(fr)):
            up = row[6:9]
            n = np.linalg.norm(up)
            if not n > 0:
                raise CameraError(f"camera path frame {f:g}: the interpolated up vector is zero")
            try:
                out.append(Camera(tuple(row[0:3]), tuple(row[3:6]), tuple(up / n), float(row[9]),
                                  width, height))
            except CameraError as exc:
                raise CameraError(f"camera path frame {f:g}: {exc}") from None
        return out


def _vec(v: object, what: str) -> tuple[float, float, float]:
    try:
        a = np.asarray(v, np.float64).reshape(-1)
    except (TypeError, ValueError):
        a = np.empty(0)
    if a.shape != (3,) or not np.isfinite(a).all():
        raise ValueError(f"{what} must be 3 finite numbers, got {v!r}")
    return float(a[0]), float(a[1]), float(a[2])


def load_camera_path(path: str | os.PathLike[str], *, fps: float | None = None,
                     target: npt.ArrayLike = (0.0, 0.0, 0.0), up: npt.ArrayLike = (0.0, 0.0, 1.0),
                     fov: float = 30.0) -> CameraPath:
    """Read a keyframe JSON file (format in the module docstring).

    ``fps`` (frames per second) converts ``t`` keys; it overrides the file's ``fps``
    (default 30). ``target``, ``up`` and ``fov`` are the defaults of the first keyframe.
    Errors are :class:`luxel.errors.ReadError` naming the file and the keyframe.
    """
    p = Path(path)
    try:
        data = json.loads(p.read_text())
    except json.JSONDecodeError as exc:
        raise ReadError(p, f"not valid JSON: {exc.msg}", line=exc.lineno) from None
    except UnicodeDecodeError:
        raise ReadError(p, "not a JSON text file") from None
    if isinstance(data, list):
        data = {"keyframes": data}
    if not isinstance(data, dict) or not isinstance(data.get("keyframes"), list):
        raise ReadError(p, "expected a list of keyframes or an object with \"keyframes\": [...]")
    unknown = set(data) - {"fps", "interpolation", "keyframes"}
    if unknown:
        raise ReadError(p, f"unknown key(s) {', '.join(sorted(unknown))} (allowed: fps, "
                           "interpolation, keyframes)")
    rate = float(fps if fps is not None else data.get("fps", 30.0))
    if not (math.isfinite(rate) and rate > 0):
        raise ReadError(p, f"fps must be positive, got {rate}")
    keys: list[Keyframe] = []
    prev = {"target": _vec(target, "target"), "up": _vec(up, "up"), "fov": float(fov)}
    for n, k in enumerate(data["keyframes"]):
        try:
            if not isinstance(k, dict):
                raise ValueError("must be an object like {\"frame\": 0, \"eye\": [x, y, z]}")
            unknown = set(k) - {"t", "frame", "eye", "target", "up", "fov"}
            if unknown:
                raise ValueError(f"unknown key(s) {', '.join(sorted(unknown))}")
            if ("t" in k) == ("frame" in k):
                raise ValueError("needs exactly one of \"t\" (seconds) or \"frame\"")
            when = float(k["frame"]) if "frame" in k else float(k["t"]) * rate
            if not math.isfinite(when) or when < 0:
                raise ValueError(f"the time must be finite and >= 0, got {when}")
            if "eye" not in k:
                raise ValueError("needs \"eye\"")
            eye = _vec(k["eye"], "eye")
            tgt = _vec(k["target"], "target") if "target" in k else prev["target"]
            upv = _vec(k["up"], "up") if "up" in k else prev["up"]
            fv = float(k.get("fov", prev["fov"]))
            if not 0 < fv < 180:
                raise ValueError(f"fov must be in (0, 180) degrees, got {fv}")
            Camera(eye, tgt, upv, fv, 2, 2)  # fails early on a degenerate keyframe
        except (ValueError, TypeError, CameraError) as exc:
            raise ReadError(p, f"keyframe {n}: {exc}") from None
        if keys and when <= keys[-1].frame:
            raise ReadError(p, f"keyframe {n}: frame {when:g} is not after the previous "
                               f"keyframe's {keys[-1].frame:g}")
        keys.append(Keyframe(when, eye, tgt, upv, fv))
        prev = {"target": tgt, "up": upv, "fov": fv}
    if not keys:
        raise ReadError(p, "no keyframes")
    interp = data.get("interpolation", "smooth")
    if interp not in INTERPOLATIONS:
        raise ReadError(p, f"interpolation must be \"smooth\" or \"linear\", got {interp!r}")
    return CameraPath(tuple(keys), interp)
