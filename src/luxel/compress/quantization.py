"""Vector quantisation of textures: a codebook of K textures and one index per particle.

Two encoders build the codebook by Ward's pairwise nearest neighbour clustering
(paper 4.2): ``method='exact'`` is the exact PNN (:mod:`._pnn`: on the matrix of squared
distances when it fits :data:`MATRIX_BYTES`, else the point search), ``method='fast'``
runs the matrix PNN inside cells of a principal-direction tree with a global merge
threshold, over a few levels (:mod:`._cells`). Both start from the distinct textures
with their multiplicities (exact for Ward: duplicates merge first at zero cost; found by
hashing, :mod:`._rows`). All-zero textures get codeword 0, an exact zero, whenever there
are any.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._cells import cells_vq, weighted_means
from ._common import CompressError, Decodes, check_textures, zero_mask
from ._pnn import labels_from_merges, pnn, pnn_matrix
from ._rows import first_of_equal, row_hashes
from .metrics import Metrics, measure
from .principal import moments, principal_axes

#: Default cell size of the fast method (textures per cell, at most: the cells are
#: ceil(U / cell) of equal size); measured in docs/compress.md (issue 19: 3072 with equal
#: cells costs what 4096 with halved cells cost at 100k-200k, where those were 3,125).
FAST_CELL = 3072
#: Largest cell: its condensed distance matrix is MAX_CELL^2 / 2 float64 (1 GiB) per thread.
MAX_CELL = 16384


@dataclass(frozen=True, eq=False)
class VQ(Decodes):
    """Codebook and per-particle ``index`` (N,) uint16 (K <= 65536) or uint32.

    ``codebook`` is (K, res, res) float32, or uint8 codes with ``scale`` (T = code *
    scale; scale = max(1, largest codeword T) / 255, so textures on the 8-bit grid k/255
    stay representable). Codeword 0 is all zeros when the input had black textures
    (``zero_code``).
    """

    codebook: np.ndarray
    index: np.ndarray
    zero_code: bool = False
    method: str = "exact"
    scale: float | None = None
    metrics: Metrics | None = field(default=None, compare=False)

    @property
    def n(self) -> int:
        """Number of particles N."""
        return len(self.index)

    @property
    def size(self) -> int:
        """Codebook size K."""
        return len(self.codebook)

    @property
    def nbytes(self) -> int:
        """Bytes needed to decode: codebook plus index."""
        return int(self.codebook.nbytes + self.index.nbytes + (4 if self.scale else 0))

    @property
    def params(self) -> dict[str, Any]:
        """Parameters of the representation (JSON-friendly)."""
        return {"kind": "vq", "size": self.size, "method": self.method, "n": self.n,
                "zero_code": self.zero_code, "res": int(self.codebook.shape[-1]),
                "codebook": str(self.codebook.dtype)}

    def codebook_f32(self) -> np.ndarray:
        """(K, res, res) float32 codewords (dequantised when stored as uint8)."""
        if self.scale is None:
            return self.codebook
        return self.codebook.astype(np.float32) * np.float32(self.scale)

    def decode(self) -> np.ndarray:
        """(N, res, res) float32: the codeword of every particle."""
        return self.codebook_f32()[self.index]

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Arrays that :meth:`from_arrays` turns back into this object."""
        d = {"codebook": self.codebook, "index": self.index,
             "zero_code": np.array(self.zero_code)}
        if self.scale is not None:
            d["scale"] = np.array(self.scale, dtype=np.float32)
        return d

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], method: str = "exact") -> "VQ":
        """Inverse of :meth:`to_arrays` (metrics are not stored there: ``None``)."""
        scale = float(arrays["scale"]) if "scale" in arrays else None
        return cls(codebook=np.asarray(arrays["codebook"]), index=np.asarray(arrays["index"]),
                   zero_code=bool(arrays["zero_code"]), method=method, scale=scale)


def _target_size(n_all: int, size, ratio, max_distortion) -> int | None:
    if size is not None and ratio is not None:
        raise CompressError("give size or ratio, not both")
    if size is None and ratio is None:
        if max_distortion is None:
            raise CompressError("give size, ratio or max_distortion")
        return None
    if ratio is not None:
        if not np.isfinite(ratio) or ratio < 1:
            raise CompressError(f"ratio must be >= 1 (textures per codeword), got {ratio!r}")
        size = max(1, int(round(n_all / ratio)))
    if not isinstance(size, (int, np.integer)) or size < 1:
        raise CompressError(f"size must be a positive integer, got {size!r}")
    if size > n_all:
        raise CompressError(f"codebook size {size} exceeds the number of textures {n_all}")
    return int(size)


def _distinct(flat: np.ndarray) -> tuple:
    """The distinct non-black rows of ``flat`` (N, T) float32 with their multiplicities
    (rows compared bit for bit): (zero mask (N,), indices of the non-black rows, any
    black, distinct rows (U, T) in the order of their first occurrence, each non-black
    row's distinct index, counts (U,)). Hashed (:mod:`._rows`), not sorted: linear in N."""
    zero = zero_mask(flat)
    nz = np.flatnonzero(~zero)
    if len(nz) == 0:
        raise CompressError("all textures are black: nothing to quantise (use cull)")
    bits = flat.view(np.uint32)
    h = row_hashes(bits, nz)
    rep = first_of_equal(bits, nz, np.argsort(h, kind="stable"), h)
    first = np.flatnonzero(rep == np.arange(len(nz)))
    ident = np.empty(len(nz), dtype=np.int64)
    ident[first] = np.arange(len(first))
    inv = ident[rep]
    cnt = np.bincount(inv, minlength=len(first))
    # all distinct and none black (noisy bakes): the input itself, no copy
    u = flat if len(first) == len(flat) else flat[nz[first]]
    return zero, nz, bool(zero.any()), u, inv, cnt


#: Largest distance matrix (bytes) the exact PNN keeps (:func:`._pnn.pnn_matrix`: the
#: upper triangle in float64, 1.6 GB at 20,000 distinct textures); above it the point
#: search (:func:`._pnn.pnn`, memory O(N d), the same merges, slower).
MATRIX_BYTES = 2 << 30


def _exact_merges(u: np.ndarray, w: np.ndarray, kmin: int, max_sse: float) -> np.ndarray:
    """Merges (S, 2) of the exact Ward PNN of the distinct textures ``u`` (U, D) with
    weights ``w`` (U,): from their distance matrix when it fits :data:`MATRIX_BYTES`
    (issue 19: 13x faster at 5,000 textures), else by the point search in their
    principal axes (distances unchanged; the partial distortion search aborts sooner)."""
    U = len(u)
    if U * (U - 1) // 2 * 8 <= MATRIX_BYTES:
        return pnn_matrix(u, w.copy(), kmin, max_sse)[0]
    mean, cov, _ = moments(u, weights=w)
    V = principal_axes(cov)[1]
    X = np.empty(u.shape)
    for s in range(0, U, 65536):
        X[s:s + 65536] = (u[s:s + 65536].astype(np.float64) - mean) @ V
    return pnn(X, w.copy(), kmin, max_sse)[0]


def vq(textures: np.ndarray, size: int | None = None, ratio: float | None = None,
       method: str = "exact", seed: int = 0, max_distortion: float | None = None,
       cell: int = FAST_CELL, codebook: str = "float32") -> VQ:
    """Vector-quantise textures with Ward's PNN clustering.

    Parameters
    ----------
    textures : (N, res, res) float
        T values, not all zero.
    size : int, optional
        Codebook size K (codeword 0 = zeros included when there are black textures).
    ratio : float, optional
        Textures per codeword, K = round(N / ratio) (4 means a 4:1 codebook).
    method : 'exact' | 'fast'
        Exact PNN (O(N^2) time; up to about 23,000 distinct textures from a distance
        matrix of N^2 / 2 float64, 1.6 GB at 20,000, beyond that slower, in O(N) memory),
        or PNN in cells of ``cell`` textures with a global threshold (O(N cell) time,
        memory O(N) plus threads x cell^2 / 2 float64; for 0.5M-1M textures).
    seed : int
        Unused (both methods are deterministic); kept for API stability.
    max_distortion : float, optional
        Stop merging before the MSE per texel (over all N) would exceed this; with
        size/ratio, whichever comes first (measured before codebook quantisation).
    cell : int
        Cell size of the fast method (textures per cell, at most; 2 .. 16384): the
        distinct textures are split into ceil(U / cell) cells of equal size, so the cost
        per texture does not depend on N.
    codebook : 'float32' | 'uint8'
        Storage of the codewords; uint8 is what a raw store keeps per texel (then a 4:1
        codebook is about 4:1 in bytes too).
    """
    del seed
    x = check_textures(textures)
    if method not in ("exact", "fast"):
        raise CompressError(f"method must be 'exact' or 'fast', got {method!r}")
    if max_distortion is not None and not (np.isfinite(max_distortion) and max_distortion >= 0):
        raise CompressError(f"max_distortion must be finite and >= 0, got {max_distortion!r}")
    if codebook not in ("float32", "uint8"):
        raise CompressError(f"codebook must be 'float32' or 'uint8', got {codebook!r}")
    if not isinstance(cell, (int, np.integer)) or not 2 <= cell <= MAX_CELL:
        # a cell's distances are cell^2 / 2 float64 per thread (1 GiB at the maximum)
        raise CompressError(f"cell must be an integer in [2, {MAX_CELL}], got {cell!r}")
    t0 = time.perf_counter()
    N = len(x)
    flat = x.reshape(N, -1)
    K = _target_size(N, size, ratio, max_distortion)
    zero, nz, has_zero, u, inv, cnt = _distinct(flat)
    U = len(u)
    Kn = None
    if K is not None:
        Kn = K - int(has_zero)
        if Kn < 1:
            raise CompressError("size must be >= 2 when there are black textures "
                                "(codeword 0 is reserved for them)")
        if Kn > U:
            d = U + int(has_zero)
            # Mostly-black bakes (AO: over half the textures) have few distinct textures.
            raise CompressError(f"codebook size {K} exceeds the number of distinct "
                                f"textures {d}: ask for size <= {d} or a ratio >= "
                                f"{math.ceil(N / d * 10) / 10:g} ({d} codewords already "
                                "reproduce them exactly)")
    D = flat.shape[1]
    max_sse = np.inf if max_distortion is None else float(max_distortion) * N * D
    w = cnt.astype(np.float64)
    if method == "exact":
        lab = labels_from_merges(U, _exact_merges(u, w, 1 if Kn is None else Kn, max_sse))
    else:
        # the cells need the leading principal axes only, for their splits: a fixed
        # stride of at most 65536 distinct rows gives them (the full weighted covariance
        # of 0.5M rows took 44 s at load 9), and the points only for their distances
        # (any basis): no rotated float64 copy of them all
        rows = np.arange(0, U, max(1, U // 65536))
        _, cov, _ = moments(u, rows, weights=w[rows])
        V = principal_axes(cov)[1]
        lab = cells_vq(u, w.copy(), Kn, max_sse, int(cell), V[:, :min(32, D)].copy())
    rep = _build(x, u, w, lab, inv, nz, has_zero, codebook, method)
    enc = time.perf_counter() - t0
    object.__setattr__(rep, "metrics", measure(rep, x, enc))
    return rep


def _build(x, u, w, lab, inv, nz, has_zero, codebook, method) -> VQ:
    """The VQ of labels ``lab`` (U,) of the distinct textures ``u`` (weights w)."""
    N, D = len(x), u.shape[1]
    k_found = int(lab.max()) + 1
    cb = weighted_means(u, w, lab, k_found)[0].astype(np.float32)
    K_all = k_found + int(has_zero)
    book = np.zeros((K_all, D), dtype=np.float32)
    book[int(has_zero):] = cb
    scale = None
    if codebook == "uint8":
        scale = float(max(1.0, float(book.max()))) / 255.0
        book = np.clip(np.rint(book / np.float32(scale)), 0, 255).astype(np.uint8)
    dtype = np.uint16 if K_all <= 65536 else np.uint32
    index = np.zeros(N, dtype=dtype)
    index[nz] = (lab[inv.ravel()] + int(has_zero)).astype(dtype)
    res = x.shape[-1]
    return VQ(codebook=book.reshape(K_all, res, res), index=index, zero_code=has_zero,
              method=method, scale=scale)


def exact_ladder(textures: np.ndarray, ratios, codebook: str = "float32") -> list[VQ]:
    """Exact PNN codebooks at several ratios from one PNN run: the merge sequence down to
    K is a prefix of the one down to any smaller K (the merges are greedy and the same),
    so the run to the largest ratio gives every other one. Returns one :class:`VQ` per
    ratio (in the order given), each identical to ``vq(textures, ratio=r)``; each one's
    ``metrics.encode_s`` is the whole run's time (shared)."""
    x = check_textures(textures)
    t0 = time.perf_counter()
    N = len(x)
    flat = x.reshape(N, -1)
    Ks = [_target_size(N, None, float(r), None) for r in ratios]
    zero, nz, has_zero, u, inv, cnt = _distinct(flat)
    U = len(u)
    Kns = [K - int(has_zero) for K in Ks]
    if min(Kns) < 1 or max(Kns) > U:
        raise CompressError(f"ratios {list(ratios)} need 1..{U} non-black codewords")
    merges = _exact_merges(u, cnt.astype(np.float64), min(Kns), np.inf)
    w = cnt.astype(np.float64)
    reps = [_build(x, u, w, labels_from_merges(U, merges[:U - Kn]), inv, nz, has_zero,
                   codebook, "exact") for Kn in Kns]
    enc = time.perf_counter() - t0
    for r in reps:
        object.__setattr__(r, "metrics", measure(r, x, enc))
    return reps
