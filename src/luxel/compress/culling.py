"""Cull: drop the all-black textures of particles that receive no light (paper 4.2)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._common import CompressError, Decodes, check_textures, pack_mask, unpack_mask, zero_mask
from .metrics import Metrics, measure


@dataclass(frozen=True, eq=False)
class Culled(Decodes):
    """Textures with the all-zero ones removed; lossless.

    ``mask`` (N,) bool is True for kept particles; ``textures`` (M, res, res) float32 are
    the kept textures in particle order. ``nbytes`` counts the kept float32 texels and the
    mask at one bit per particle (the store would keep the texels at one byte each:
    ``mask.sum() * res**2 + ceil(N / 8)`` bytes).
    """

    mask: np.ndarray
    textures: np.ndarray
    metrics: Metrics | None = field(default=None, compare=False)

    @property
    def n(self) -> int:
        """Number of particles N."""
        return len(self.mask)

    @property
    def kept(self) -> np.ndarray:
        """(M,) int64 indices of the kept particles, ascending."""
        return np.flatnonzero(self.mask)

    @property
    def fraction_removed(self) -> float:
        """Fraction of particles whose texture was all zero."""
        return 1.0 - len(self.textures) / self.n

    @property
    def nbytes(self) -> int:
        """Bytes needed to decode: kept texels plus the 1-bit-per-particle mask."""
        return int(self.textures.nbytes + (self.n + 7) // 8)

    @property
    def params(self) -> dict[str, Any]:
        """Parameters of the representation (JSON-friendly)."""
        return {"kind": "cull", "n": self.n, "res": int(self.textures.shape[-1])}

    def decode(self) -> np.ndarray:
        """(N, res, res) float32: the input, culled textures back as zeros."""
        res = self.textures.shape[-1]
        out = np.zeros((self.n, res, res), dtype=np.float32)
        out[self.mask] = self.textures
        return out

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Arrays that :meth:`from_arrays` turns back into this object."""
        return {"mask_bits": pack_mask(self.mask), "n": np.array(self.n, dtype=np.int64),
                "textures": self.textures}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> "Culled":
        """Inverse of :meth:`to_arrays` (metrics are not stored there: ``None``)."""
        n = int(arrays["n"])
        return cls(mask=unpack_mask(arrays["mask_bits"], n),
                   textures=np.asarray(arrays["textures"], dtype=np.float32))


def cull(textures: np.ndarray) -> Culled:
    """Remove textures whose texels are all exactly zero.

    Parameters
    ----------
    textures : (N, res, res) float
        T values. All-black input is allowed here (M = 0) but not by :func:`vq` / :func:`pca`.

    Returns
    -------
    Culled, with ``kept`` (M,) int64 indices, ``fraction_removed`` and ``metrics``.
    """
    x = check_textures(textures)
    t = time.perf_counter()
    mask = ~zero_mask(x.reshape(len(x), -1))
    rep = Culled(mask=mask, textures=x[mask])
    enc = time.perf_counter() - t
    object.__setattr__(rep, "metrics", measure(rep, x, enc))
    return rep


__all__ = ["Culled", "CompressError", "cull"]
