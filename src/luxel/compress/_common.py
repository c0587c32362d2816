"""Validation and small helpers shared by the compression modules (no numba here)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .._plts import PLTs
from ..errors import CompressError


class Decodes:
    """What every representation offers besides ``decode()`` (the array): the decoded
    textures as :class:`luxel.PLTs`, the type ``luxel.bake`` and ``Store.plts`` return."""

    def plts(self, bake_params: dict[str, Any] | None = None, frame: int = 0) -> PLTs:
        """The decoded textures (N, res, res) float32 as PLTs of scene frame ``frame``;
        ``params``: ``bake_params`` (the parameters of the bake the representation was made
        from, e.g. a store's ``plt_status(k)["params"]``) plus ``"representation"``: this
        representation's own ``params``."""
        params = {**(bake_params or {}), "representation": self.params}  # type: ignore[attr-defined]
        return PLTs(self.decode(), params, (int(frame),))  # type: ignore[attr-defined]


def check_textures(textures: object, *, name: str = "textures") -> np.ndarray:
    """Validate ``(N, res, res)`` texture values and return them as C-contiguous float32.

    Raises :class:`CompressError` for a wrong shape, an empty array, or non-finite values.
    Integer arrays are rejected: the API takes T values, not stored uint8 codes.
    """
    a = np.asarray(textures)
    if a.ndim != 3 or a.shape[1] != a.shape[2]:
        raise CompressError(f"{name} must have shape (N, res, res), got {a.shape}")
    if a.shape[0] == 0 or a.shape[1] == 0:
        raise CompressError(f"{name} is empty (shape {a.shape})")
    if not np.issubdtype(a.dtype, np.floating):
        raise CompressError(f"{name} must hold float T values, got dtype {a.dtype} "
                            "(convert stored uint8 codes to T values first)")
    a = np.ascontiguousarray(a, dtype=np.float32)
    # Checking the sum first is a fast path: finite sum implies no NaN/inf (no overflow for T~1).
    if not np.isfinite(a.sum(dtype=np.float64)):
        bad = int(np.count_nonzero(~np.isfinite(a.reshape(len(a), -1)).all(axis=1)))
        raise CompressError(f"{name} has non-finite values in {bad} texture(s)")
    return a


def zero_mask(flat: np.ndarray, chunk: int = 65536) -> np.ndarray:
    """(N,) bool: True where every texel of a row of ``flat`` (N, D) is exactly zero."""
    out = np.empty(len(flat), dtype=bool)
    for s in range(0, len(flat), chunk):
        out[s:s + chunk] = ~np.any(flat[s:s + chunk], axis=1)
    return out


def pack_mask(mask: np.ndarray) -> np.ndarray:
    """Bit-packed (ceil(N/8),) uint8 form of a boolean mask (1 bit per particle)."""
    return np.packbits(mask.astype(bool))


def unpack_mask(packed: np.ndarray, n: int) -> np.ndarray:
    """Inverse of :func:`pack_mask` for ``n`` particles."""
    return np.unpackbits(np.asarray(packed, dtype=np.uint8), count=n).astype(bool)
