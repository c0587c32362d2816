"""Linear float image -> 8-bit sRGB, fast enough for streaming frames (a numba kernel).

``luxel.rendering.to_srgb8`` evaluates the sRGB transfer function per pixel in float64 (about
60 ms for 1024x1024 here); the server-side viewer mode needs the same bytes in a few
milliseconds, so it quantises the clipped linear value to one of ``LUT_SIZE`` levels and
looks the 8-bit code up. With 2^14 levels the code differs from ``to_srgb8`` by at most one
level (tested), only in the darkest shades where sRGB is steepest.
"""

from __future__ import annotations

import numba
import numpy as np

from ..config import pjit
from ..rendering.colors import linear_to_srgb

LUT_SIZE = 1 << 14
_LUT = np.round(linear_to_srgb(np.arange(LUT_SIZE) / (LUT_SIZE - 1)) * 255.0).astype(np.uint8)


@pjit
def _srgb8_kernel(img, lut, out):
    h, w = img.shape[0], img.shape[1]
    top = lut.shape[0] - 1
    for i in numba.prange(h):
        for j in range(w):
            for c in range(3):
                x = img[i, j, c]
                # NaN compares false both ways and lands on level 0, as to_srgb8's nan -> 0.
                if x > 0.0:
                    q = int(x * top + 0.5) if x < 1.0 else top
                else:
                    q = 0
                out[i, j, c] = lut[q]


def srgb8(image: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """(H, W, 3) linear float32 -> (H, W, 3) uint8 sRGB of clip(image, 0, 1)."""
    if out is None:
        out = np.empty(image.shape[:2] + (3,), np.uint8)
    _srgb8_kernel(image, _LUT, out)
    return out
