"""Scalable VQ: exact Ward PNN inside cells of a principal-direction tree, with one global
merge threshold across cells.

Within a cell the PNN merge costs are non-decreasing (Ward is reducible), so the global
exact PNN would interleave the cells' merge sequences in cost order if no merge ever
crossed a cell. We therefore run every cell's PNN further than its proportional share of
codewords, then take the globally cheapest N - K merges (a prefix of each cell's
sequence). Cells with little variance thus get fewer codewords than cells with much, as
in the global algorithm; the only loss is the merges across cell boundaries.

Inside a cell the PNN runs on the cell's matrix of squared distances
(:func:`._pnn.tri_pnn`: BLAS Gram blocks once, then O(cell) per merge). Issue 19 measured
the point search it replaced at 209 s for 100k textures (load 3.4); see docs/compress.md.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from ..config import get_threads, njit, pjit
from ._pnn import _labels, tri_distances, tri_pnn


def partition(P: np.ndarray, cell: int, iters: int = 6) -> list[np.ndarray]:
    """Split the rows of ``P`` (N, p) float into ceil(N / cell) cells of equal size (to
    one row) by recursive splits along each node's principal direction (power
    iteration), each at the quantile of its share of cells. Returns the row indices of
    each cell, each sorted.

    Equal cells of about ``cell`` rows whatever N (issue 19): halving at the median made
    cells of N / 2^ceil(log2(N / cell)) rows, between cell / 2 and cell depending on N,
    and a cell's PNN costs O(size^2), so the cost per texture rose and fell with N
    (3,125 rows per cell at 100k and 200k, 3,906 at 0.5M: the +38% CPU per texture)."""
    out: list[np.ndarray] = []
    stack = [(np.arange(len(P)), -(-len(P) // cell))]
    while stack:
        idx, c = stack.pop()
        if c <= 1:
            out.append(np.sort(idx))
            continue
        x = P[idx]
        mu = x.mean(axis=0)
        v = np.zeros(P.shape[1])
        v[np.argmax(x.var(axis=0))] = 1.0
        for _ in range(iters):  # power iteration on the node covariance, no D x D matrix
            v = (x @ v - mu @ v) @ x - (x @ v - mu @ v).sum() * mu
            nv = np.linalg.norm(v)
            if nv == 0.0:
                break
            v /= nv
        proj = x @ v
        c1 = c // 2
        h = (len(idx) * c1) // c
        part = np.argpartition(proj, h)
        stack.append((idx[part[:h]], c1))
        stack.append((idx[part[h:]], c - c1))
    return out


@pjit
def _batch_pnn(buf, sizes, wbuf, kmin, merges, costs, counts):
    """:func:`._pnn.tri_pnn` on every cell q of a batch: its condensed squared distances in
    buf[q] (m = sizes[q] points), weights wbuf[q, :m]; merges[q], costs[q], counts[q]
    out."""
    for q in prange(len(sizes)):
        m = sizes[q]
        counts[q] = tri_pnn(buf[q], m, wbuf[q, :m].copy(), kmin[q], np.inf, merges[q],
                            costs[q])


def _cells_merges(X: np.ndarray, n: np.ndarray, cells: list, kmin: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every cell's Ward PNN down to kmin[c] clusters: (merges (U, 2) int64 local slots
    and costs (U,) float64, cell c's from the row where its points start in the order of
    ``cells``, and the merge count of each cell). A batch of as many cells as threads at a
    time: their squared distances by BLAS, then their PNNs in parallel; memory is threads x
    cell^2 / 2 float64, whatever U."""
    U = sum(len(c) for c in cells)
    merges = np.zeros((U, 2), dtype=np.int64)
    costs = np.full(U, np.inf)
    counts = np.zeros(len(cells), dtype=np.int64)
    B = max(1, min(get_threads(), len(cells)))
    cmax = max(len(c) for c in cells)
    buf = np.empty((B, cmax * (cmax - 1) // 2))
    wbuf = np.zeros((B, cmax))
    mg = np.zeros((B, cmax, 2), dtype=np.int64)
    cs = np.full((B, cmax), np.inf)
    cnt = np.zeros(B, dtype=np.int64)
    off = 0
    for s in range(0, len(cells), B):
        batch = cells[s:s + B]
        sizes = np.array([len(c) for c in batch], dtype=np.int64)
        for q, idx in enumerate(batch):
            m = len(idx)
            tri_distances(X[idx], out=buf[q, :m * (m - 1) // 2])
            wbuf[q, :m] = n[idx]
        _batch_pnn(buf[:len(batch)], sizes, wbuf[:len(batch)], kmin[s:s + B], mg, cs, cnt)
        for q in range(len(batch)):
            k = cnt[q]
            merges[off:off + k] = mg[q, :k]
            costs[off:off + k] = cs[q, :k]
            counts[s + q] = k
            off += sizes[q]
    return merges, costs, counts


@njit
def _cell_labels(off, merges, take):
    """(N,) int64 global labels after replaying the first take[c] merges of each cell."""
    N = off[-1]
    lab = np.empty(N, dtype=np.int64)
    base = 0
    for c in range(len(off) - 1):
        s = off[c]
        e = off[c + 1]
        loc = _labels(e - s, merges[s:s + take[c]])
        for i in range(e - s):
            lab[s + i] = base + loc[i]
        base += (e - s) - take[c]
    return lab


def cells_level(X: np.ndarray, n: np.ndarray, K: int | None, max_sse: float, cell: int,
                axes: np.ndarray, slack: float = 0.25) -> tuple[np.ndarray, float, bool]:
    """One level: labels (U,) int64 in 0..K'-1 of the weighted points ``X`` (U, d) float,
    ``n`` (U,) weights, the squared error the merges added, and whether ``max_sse``
    stopped it. Stops at ``K`` clusters or when the total squared error would exceed
    ``max_sse``. The cells split along ``X @ axes`` (``axes`` (d, p): the leading principal
    axes of the input). Each cell runs down to ``slack`` times its proportional share of
    codewords (smaller: more freedom, a little more time)."""
    U = len(X)
    P = np.empty((U, axes.shape[1]))
    mu = X[:min(U, 65536)].mean(axis=0, dtype=np.float64)
    for s in range(0, U, 65536):
        P[s:s + 65536] = (X[s:s + 65536] - mu) @ axes
    cells = partition(P, cell)
    del P
    order = np.concatenate(cells)
    off = np.zeros(len(cells) + 1, dtype=np.int64)
    off[1:] = np.cumsum([len(c) for c in cells])
    sizes = np.diff(off)
    if K is None:
        kmin = np.ones(len(cells), dtype=np.int64)
    else:
        kmin = np.maximum(1, np.floor(sizes * (K / U) * slack)).astype(np.int64)
    merges, costs, counts = _cells_merges(X, n, cells, kmin)
    # per-cell cumulative maxima guard the prefix property against rounding
    seq_cost = []
    seq_cell = []
    for c in range(len(cells)):
        cs = np.maximum.accumulate(costs[off[c]:off[c] + counts[c]])
        seq_cost.append(cs)
        seq_cell.append(np.full(len(cs), c, dtype=np.int64))
    allc = np.concatenate(seq_cost)
    allcell = np.concatenate(seq_cell)
    srt = np.argsort(allc, kind="stable")
    want = len(srt) if K is None else min(len(srt), U - K)
    csum = np.cumsum(allc[srt])
    limited = False
    if np.isfinite(max_sse):
        w2 = int(np.searchsorted(csum, max_sse, side="right"))
        limited = w2 < want
        want = min(want, w2)
    take = np.bincount(allcell[srt[:want]], minlength=len(cells)).astype(np.int64)
    lab_sorted = _cell_labels(off, merges, take)
    lab = np.empty(U, dtype=np.int64)
    lab[order] = lab_sorted
    return lab, float(csum[want - 1]) if want > 0 else 0.0, limited


@njit
def weighted_means(X, w, lab, K):
    """(K, d) float64 weighted means and (K,) total weights of the rows of X (U, d) with
    weights w (U,) by label lab (U,) in 0..K-1 (the codebook of a labelling; shared by the
    multilevel cells and the VQ's final codebook)."""
    s = np.zeros((K, X.shape[1]))
    tot = np.zeros(K)
    for i in range(X.shape[0]):
        k = lab[i]
        tot[k] += w[i]
        for q in range(X.shape[1]):
            s[k, q] += w[i] * X[i, q]
    for k in range(K):
        for q in range(X.shape[1]):
            s[k, q] /= tot[k]
    return s, tot


#: Fewest levels of :func:`cells_vq` (issue 19): with one level (2:1 and step 2) a merge
#: blocked by a cell boundary never gets a second chance; measured on 10,000 textures of
#: the suite's dense-ao-default at 2:1, fast/exact 1.0834 with one level (16.8 s), 1.0068
#: with two (step 1.414, 44.7 s), 1.0044 with three (step 1.26, 38.8 s), 1.0063 with step
#: 1.1 (121.5 s); load 7-8, so the times only rank. 4:1 and above already have >= 2
#: levels at step 2 and are unchanged. See docs/compress.md.
MIN_LEVELS = 2
#: Fewest levels when the whole reduction U / K is under 4 (2:1): on 20,000 textures of
#: dense-di-low at 2:1 two levels (step 1.414) gave fast/exact 1.0543, three (step 1.26)
#: 1.0043, four 1.0131, two with cells of 8192 0.9995 (CPU 6.6, 9.1, 9.9, 12.4 s; load
#: 13). At 4:1 two levels of step 2 gave 1.0096 there, and a third would cost ~35% more.
MIN_LEVELS_LOW = 3


def cells_vq(X: np.ndarray, n: np.ndarray, K: int | None, max_sse: float, cell: int,
             axes: np.ndarray, step: float = 2.0, min_levels: int = MIN_LEVELS) -> np.ndarray:
    """Labels (U,) int64 of the weighted points ``X`` (U, d) float32 or float64, ``n``
    (U,) weights, cells split along ``X @ axes`` (``axes`` (d, p) orthonormal columns):
    :func:`cells_level` repeated on the centroids of the previous
    level, each level dividing the cluster count by at most ``step``, with a fresh
    partition each time, so a merge that a cell boundary blocked at one level can happen
    at the next (the cells of centroids cover ever larger regions). With a target K the
    step is lowered (to no less than 1.1) so that there are at least ``min_levels``
    levels (:data:`MIN_LEVELS_LOW` when U / K < 4)."""
    if K is not None and len(X) < 4 * K:
        min_levels = max(min_levels, MIN_LEVELS_LOW)
    if K is not None and K < len(X) and min_levels > 1:
        step = min(step, max(1.1, (len(X) / K) ** (1.0 / min_levels)))
    lab = np.arange(len(X))
    pts, wts = X, n
    budget = max_sse
    while True:
        cur = len(pts)
        tgt = None if K is None else max(K, int(np.ceil(cur / step)))
        if K is None:
            tgt = int(np.ceil(cur / step))
        if tgt >= cur:
            break
        sub, used, limited = cells_level(pts, wts, tgt, budget, cell, axes)
        lab = sub[lab]
        budget -= used
        k = int(sub.max()) + 1
        if k == cur or limited or (K is not None and k <= K) or k == 1:
            break
        pts, wts = weighted_means(pts, wts, sub, k)
    return lab
