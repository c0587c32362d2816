"""PCA: mean texture + K basis textures + per-particle coefficients (paper 4.2).

The mean and covariance (D x D, D = res^2) are accumulated over chunks of textures in
float64 about a shift (the first chunk's mean, against cancellation), so 1M x 256 never
needs more than one float64 chunk beside the input. The basis is the top-K eigenvectors
of the covariance (``numpy.linalg.eigh``), which equals the right singular vectors of the
centred data. All-zero textures are culled first (a 1-bit mask) and decode exactly.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._common import CompressError, Decodes, check_textures, pack_mask, unpack_mask, zero_mask
from .metrics import Metrics, measure

CHUNK = 65536  # textures per streaming chunk


def moments(flat: np.ndarray, rows: np.ndarray | None = None, chunk: int = CHUNK,
            weights: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """Streaming mean (D,) and population covariance (D, D), both float64, and the total
    weight, of ``flat[rows]`` (all rows when ``rows`` is None), optionally weighted."""
    idx = np.arange(len(flat)) if rows is None else rows
    if len(idx) == 0:
        raise CompressError("no textures to fit")
    D = flat.shape[1]
    shift = flat[idx[:chunk]].astype(np.float64).mean(axis=0)
    s1 = np.zeros(D)
    s2 = np.zeros((D, D))
    tot = 0.0
    for s in range(0, len(idx), chunk):
        x = flat[idx[s:s + chunk]].astype(np.float64)
        x -= shift
        if weights is None:
            s1 += x.sum(axis=0)
            s2 += x.T @ x
            tot += len(x)
        else:
            w = weights[s:s + chunk].astype(np.float64)
            s1 += w @ x
            s2 += (x * w[:, None]).T @ x
            tot += float(w.sum())
    m1 = s1 / tot
    cov = s2 / tot - np.outer(m1, m1)
    return shift + m1, (cov + cov.T) / 2, tot


def principal_axes(cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(eigenvalues (D,) descending, eigenvectors (D, D) as columns) of a covariance."""
    w, v = np.linalg.eigh(cov)
    return w[::-1].copy(), np.ascontiguousarray(v[:, ::-1])


@dataclass(frozen=True, eq=False)
class PCA(Decodes):
    """PCA representation of N textures.

    ``mean`` (res, res) float32, ``basis`` (K, res, res) float32 orthonormal,
    ``coefficients`` (M, K) float16 or uint8 for the M kept (non-zero) textures,
    ``lo``/``hi`` (K,) float32 coefficient range (uint8 only: c = lo + q (hi - lo) / 255),
    ``mask`` (N,) bool of kept particles. ``eigenvalues`` (D,) float64 of the covariance
    (informative, not needed to decode and not counted in ``nbytes``).
    """

    mean: np.ndarray
    basis: np.ndarray
    coefficients: np.ndarray
    mask: np.ndarray
    lo: np.ndarray | None = None
    hi: np.ndarray | None = None
    eigenvalues: np.ndarray | None = field(default=None, compare=False)
    metrics: Metrics | None = field(default=None, compare=False)

    @property
    def n(self) -> int:
        """Number of particles N."""
        return len(self.mask)

    @property
    def k(self) -> int:
        """Number of basis textures K."""
        return len(self.basis)

    def coefficients_f32(self) -> np.ndarray:
        """(M, K) float32 dequantised coefficients."""
        c = self.coefficients
        if c.dtype == np.uint8:
            step = (self.hi - self.lo) / np.float32(255)
            return self.lo + c.astype(np.float32) * step
        return c.astype(np.float32)

    @property
    def nbytes(self) -> int:
        """Bytes needed to decode: mean, basis, coefficients, ranges, mask (if any culled)."""
        nb = self.mean.nbytes + self.basis.nbytes + self.coefficients.nbytes
        if self.lo is not None:
            nb += self.lo.nbytes + self.hi.nbytes
        if not self.mask.all():
            nb += (self.n + 7) // 8
        return int(nb)

    @property
    def params(self) -> dict[str, Any]:
        """Parameters of the representation (JSON-friendly)."""
        return {"kind": "pca", "k": self.k, "coefficients": str(self.coefficients.dtype),
                "n": self.n, "res": int(self.mean.shape[-1])}

    def decode(self) -> np.ndarray:
        """(N, res, res) float32 reconstruction; culled textures are exact zeros."""
        res = self.mean.shape[-1]
        out = np.zeros((self.n, res * res), dtype=np.float32)
        rows = np.flatnonzero(self.mask)
        b = self.basis.reshape(self.k, -1)
        m = self.mean.reshape(-1)
        for s in range(0, len(rows), CHUNK):
            c = self.coefficients[s:s + CHUNK]
            if c.dtype == np.uint8:
                c = self.lo + c.astype(np.float32) * ((self.hi - self.lo) / np.float32(255))
            out[rows[s:s + CHUNK]] = c.astype(np.float32) @ b + m
        return out.reshape(self.n, res, res)

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Arrays that :meth:`from_arrays` turns back into this object."""
        d = {"mean": self.mean, "basis": self.basis, "coefficients": self.coefficients,
             "mask_bits": pack_mask(self.mask), "n": np.array(self.n, dtype=np.int64)}
        if self.lo is not None:
            d["lo"], d["hi"] = self.lo, self.hi
        if self.eigenvalues is not None:
            d["eigenvalues"] = self.eigenvalues
        return d

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> "PCA":
        """Inverse of :meth:`to_arrays` (metrics are not stored there: ``None``)."""
        n = int(arrays["n"])
        return cls(mean=np.asarray(arrays["mean"]), basis=np.asarray(arrays["basis"]),
                   coefficients=np.asarray(arrays["coefficients"]),
                   mask=unpack_mask(arrays["mask_bits"], n),
                   lo=arrays.get("lo"), hi=arrays.get("hi"),
                   eigenvalues=arrays.get("eigenvalues"))


def pca(textures: np.ndarray, k: int = 8, coefficients: str = "float16",
        chunk: int = CHUNK) -> PCA:
    """PCA compression with ``k`` basis textures.

    Parameters
    ----------
    textures : (N, res, res) float
        T values; all-zero textures are culled (decode to exact zeros).
    k : int
        Basis textures, 1 <= k <= min(res^2, number of non-zero textures).
    coefficients : 'float16' | 'uint8'
        Storage of the (M, k) coefficients; uint8 uses a per-component [lo, hi] range, so
        a coefficient is off by at most (hi - lo) / 510.
    chunk : int
        Textures per streaming chunk (memory bound, not the result).
    """
    x = check_textures(textures)
    if coefficients not in ("float16", "uint8"):
        raise CompressError(f"coefficients must be 'float16' or 'uint8', got {coefficients!r}")
    t0 = time.perf_counter()
    N, res = len(x), x.shape[-1]
    flat = x.reshape(N, -1)
    D = flat.shape[1]
    mask = ~zero_mask(flat, chunk)
    rows = np.flatnonzero(mask)
    M = len(rows)
    if M == 0:
        raise CompressError("all textures are black: nothing to compress (use cull)")
    if not isinstance(k, (int, np.integer)) or not 1 <= k <= min(D, M):
        raise CompressError(f"k must be an integer in [1, min(res^2={D}, non-zero "
                            f"textures={M})], got {k!r}")
    mean, cov, _ = moments(flat, rows, chunk)
    w, v = principal_axes(cov)
    E = np.ascontiguousarray(v[:, :k].T, dtype=np.float32)  # (k, D)
    mean32 = mean.astype(np.float32)
    coef = np.empty((M, k), dtype=np.float32)
    for s in range(0, M, chunk):
        coef[s:s + chunk] = (flat[rows[s:s + chunk]] - mean32) @ E.T
    lo = hi = None
    if coefficients == "uint8":
        lo = coef.min(axis=0)
        hi = coef.max(axis=0)
        # a constant component (span 0) gets span 1: every code decodes to lo exactly
        hi = np.where(hi > lo, hi, lo + np.float32(1)).astype(np.float32)
        q = np.rint((coef - lo) * (np.float32(255) / (hi - lo)))
        stored = np.clip(q, 0, 255).astype(np.uint8)
    else:
        with np.errstate(under="ignore"):  # tiny coefficients flush to 0: harmless
            stored = coef.astype(np.float16)
    rep = PCA(mean=mean32.reshape(res, res), basis=E.reshape(k, res, res),
              coefficients=stored, mask=mask, lo=lo, hi=hi, eigenvalues=w)
    enc = time.perf_counter() - t0
    object.__setattr__(rep, "metrics", measure(rep, x, enc))
    return rep
