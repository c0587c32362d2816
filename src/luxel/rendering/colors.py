"""Particle colours: one colour, per-particle RGB, per-type palette, or an attribute through a colormap.

All colours handed to the kernels are *linear* RGB in [0, 1]; colours given by the user as
numbers are taken as linear too. Colormaps and the type palette are defined in sRGB (as
designers made them) and converted to linear here, so that a PNG written by luxel shows
the colormap's intended colours on a lit, unshadowed sphere facing the light.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from ..errors import RenderError
from ..scene import Frame

#: Default particle colour (sRGB), a light neutral grey close to the paper's white balls.
DEFAULT_SRGB = (0.82, 0.82, 0.84)

#: Type palette (sRGB): matplotlib's "tab10" order, which stays distinguishable for
#: colour-blind viewers in its first few entries.
_TAB10 = [
    (0.122, 0.467, 0.706), (1.000, 0.498, 0.055), (0.173, 0.627, 0.173), (0.839, 0.153, 0.157),
    (0.580, 0.404, 0.741), (0.549, 0.337, 0.294), (0.890, 0.467, 0.761), (0.498, 0.498, 0.498),
    (0.737, 0.741, 0.133), (0.090, 0.745, 0.812),
]


def srgb_to_linear(c: npt.ArrayLike) -> np.ndarray:
    """sRGB-encoded values in [0, 1] -> linear (IEC 61966-2-1), float64 array of the same shape."""
    c = np.clip(np.asarray(c, np.float64), 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(c: npt.ArrayLike) -> np.ndarray:
    """Linear values -> sRGB encoding in [0, 1] (clipped), float64 array of the same shape."""
    c = np.clip(np.asarray(c, np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * np.power(c, 1 / 2.4) - 0.055)


def type_palette(n: int) -> np.ndarray:
    """(n, 3) float32 linear RGB colours for type indices 0..n-1 (cycling after 10)."""
    return srgb_to_linear([_TAB10[k % len(_TAB10)] for k in range(n)]).astype(np.float32)


def scalar_values(frame: Frame, name: str) -> np.ndarray:
    """(N,) float64 values of attribute ``name`` (vectors -> their length; 'type' -> type index)."""
    if name == "type":
        return frame.types.astype(np.float64)
    if name not in frame.attributes:
        known = ", ".join(["type", *frame.attributes]) or "none"
        raise RenderError(f"no attribute {name!r} to colour by (available: {known})")
    a = np.asarray(frame.attributes[name], np.float64)
    if a.ndim == 2:
        a = np.linalg.norm(a, axis=1)
    elif a.ndim != 1:
        raise RenderError(f"attribute {name!r} has shape {a.shape}; need (N,) or (N, k)")
    return a


def colormap(values: np.ndarray, cmap: str = "viridis",
             vrange: Sequence[float] | None = None) -> tuple[np.ndarray, tuple[float, float]]:
    """Map (N,) values through a matplotlib colormap; returns ((N, 3) float32 linear RGB, (lo, hi)).

    ``vrange`` (lo, hi) defaults to the finite min and max; values outside are clamped, NaN
    maps to mid grey.
    """
    import matplotlib  # deferred: a render without a colormap should not pay for matplotlib

    try:
        cm = matplotlib.colormaps[cmap]
    except KeyError:
        raise RenderError(f"unknown colormap {cmap!r} (see matplotlib.colormaps)") from None
    finite = np.isfinite(values)
    if vrange is None:
        lo, hi = (float(values[finite].min()), float(values[finite].max())) if finite.any() else (0.0, 1.0)
    else:
        lo, hi = float(vrange[0]), float(vrange[1])
        if not (np.isfinite(lo) and np.isfinite(hi)) or hi < lo:
            raise RenderError(f"colour range must be two finite numbers lo <= hi, got {vrange}")
    span = hi - lo if hi > lo else 1.0
    x = np.clip((np.where(finite, values, lo) - lo) / span, 0.0, 1.0)
    rgb = srgb_to_linear(cm(x)[:, :3])
    rgb[~finite] = srgb_to_linear([0.5, 0.5, 0.5])
    return rgb.astype(np.float32), (lo, hi)


def resolve_colors(frame: Frame, colors: object = None, cmap: str = "viridis",
                   vrange: Sequence[float] | None = None) -> np.ndarray:
    """The (N, 3) float32 C-contiguous linear RGB colour of every particle of ``frame``.

    ``colors`` may be:

    * ``None``: by type when the frame has several types, else :data:`DEFAULT_SRGB`;
    * ``"type"``: the type palette;
    * the name of an attribute: its values (or vector lengths) through ``cmap`` over ``vrange``;
    * 3 numbers: one linear RGB colour for all;
    * an (N, 3) array: linear RGB per particle.
    """
    n = len(frame)
    if colors is None:
        if len(frame.type_names) > 1:
            colors = "type"
        else:
            colors = srgb_to_linear(DEFAULT_SRGB)
    if isinstance(colors, str):
        if colors == "type":
            out = type_palette(len(frame.type_names))[frame.types]
        else:
            out, _ = colormap(scalar_values(frame, colors), cmap, vrange)
        return np.ascontiguousarray(out, np.float32)
    try:
        a = np.asarray(colors, np.float64) if not isinstance(colors, np.ndarray) else colors
    except (TypeError, ValueError):
        raise RenderError(f"cannot use {colors!r} as colours") from None
    if a.shape == (3,):
        if not np.isfinite(a).all() or a.min() < 0:
            raise RenderError("colours must be finite and non-negative (linear RGB)")
        out = np.empty((n, 3), np.float32)
        out[:] = a
        return out
    if a.shape != (n, 3):
        raise RenderError(f"colours must be 3 numbers or an ({n}, 3) array, got shape {a.shape}")
    if not np.isfinite(a).all() or a.min() < 0:
        raise RenderError("colours must be finite and non-negative (linear RGB)")
    return np.ascontiguousarray(a, np.float32)
