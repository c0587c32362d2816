"""Image output: linear float images to 8-bit sRGB PNG and to .npy.

The renderer's images are linear RGB (H, W, 3) float32. ``to_srgb8`` multiplies by
``exposure``, clips to [0, 1] and applies the sRGB transfer function (no other tone
mapping), so a PNG pixel is sRGB(clip(exposure * linear)).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .colors import linear_to_srgb


def to_srgb8(image: np.ndarray, exposure: float = 1.0) -> np.ndarray:
    """(H, W, 3) linear float -> (H, W, 3) uint8 sRGB."""
    img = np.asarray(image, np.float64)
    if img.ndim != 3 or img.shape[2] not in (3, 4):
        raise ValueError(f"image must have shape (H, W, 3), got {img.shape}")
    rgb = linear_to_srgb(np.nan_to_num(img[..., :3] * exposure, nan=0.0))
    return np.round(rgb * 255.0).astype(np.uint8)


def _atomic_write(path: Path, write) -> None:
    # Write beside the target and rename: a crash never leaves a truncated image behind.
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_png(path: str | os.PathLike[str], image: np.ndarray, exposure: float = 1.0) -> Path:
    """Write a linear (H, W, 3) image as an 8-bit sRGB PNG; returns the path."""
    from PIL import Image

    p = Path(path)
    data = to_srgb8(image, exposure)
    _atomic_write(p, lambda t: Image.fromarray(data, "RGB").save(t, format="PNG"))
    return p


def write_npy(path: str | os.PathLike[str], image: np.ndarray) -> Path:
    """Write the linear float32 (H, W, 3) image as .npy; returns the path."""
    p = Path(path)
    arr = np.ascontiguousarray(image, np.float32)

    def w(t: Path) -> None:
        with open(t, "wb") as fh:
            np.save(fh, arr)

    _atomic_write(p, w)
    return p
