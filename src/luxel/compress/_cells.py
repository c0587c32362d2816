"""Scalable VQ: exact Ward PNN inside cells of a principal-direction tree, with one global
merge threshold across cells.

Within a cell the PNN merge costs are non-decreasing (Ward is reducible), so the global
exact PNN would interleave the cells' merge sequences in cost order if no merge ever
crossed a cell. We therefore run every cell's PNN further than its proportional share of
codewords, then take the globally cheapest N - K merges (a prefix of each cell's
sequence). Cells with little variance thus get fewer codewords than cells with much, as
in the global algorithm; the only loss is the merges across cell boundaries.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from ..config import njit, pjit
from ._pnn import _init_serial, _labels, _merge_loop


def partition(P: np.ndarray, cell: int, iters: int = 6) -> list[np.ndarray]:
    """Split the rows of ``P`` (N, p) float into cells of at most ``cell`` rows by
    recursive median splits along each node's principal direction (power iteration).
    Returns the row indices of each cell, each sorted."""
    out: list[np.ndarray] = []
    stack = [np.arange(len(P))]
    while stack:
        idx = stack.pop()
        if len(idx) <= cell:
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
        h = len(idx) // 2
        part = np.argpartition(proj, h)
        stack.append(idx[part[:h]])
        stack.append(idx[part[h:]])
    return out


@pjit
def _cells_pnn(X, n, off, kmin, merges, costs, counts):
    """PNN in every cell c (rows off[c]:off[c+1] of X, weights n) down to kmin[c] clusters.
    Cell c writes its merges (local slots) and costs from row off[c] of merges/costs and
    its merge count into counts[c]. X and n are consumed."""
    for c in prange(len(off) - 1):
        s = off[c]
        e = off[c + 1]
        Xc = X[s:e]
        nc = n[s:e]
        m = e - s
        ids = np.arange(m)
        nn = np.full(m, -1, dtype=np.int64)
        cost = np.full(m, np.inf)
        _init_serial(Xc, nc, ids, nn, cost)
        mg, cs = _merge_loop(Xc, nc, nn, cost, kmin[c], np.inf)
        k = mg.shape[0]
        merges[s:s + k] = mg
        costs[s:s + k] = cs
        counts[c] = k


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
                slack: float = 0.25) -> tuple[np.ndarray, float, bool]:
    """One level: labels (U,) int64 in 0..K'-1 of the weighted points ``X`` (U, d) float64
    (rotated to principal axes), ``n`` (U,) weights, the squared error the merges added,
    and whether ``max_sse`` stopped it. Stops at ``K`` clusters or when the total squared
    error would exceed ``max_sse``. Each cell runs down to ``slack`` times its
    proportional share of codewords (smaller: more freedom, a little more time)."""
    U = len(X)
    cells = partition(X[:, :min(32, X.shape[1])], cell)
    order = np.concatenate(cells)
    off = np.zeros(len(cells) + 1, dtype=np.int64)
    off[1:] = np.cumsum([len(c) for c in cells])
    sizes = np.diff(off)
    if K is None:
        kmin = np.ones(len(cells), dtype=np.int64)
    else:
        kmin = np.maximum(1, np.floor(sizes * (K / U) * slack)).astype(np.int64)
    Xo = np.ascontiguousarray(X[order])
    no = np.ascontiguousarray(n[order], dtype=np.float64)
    merges = np.zeros((U, 2), dtype=np.int64)
    costs = np.full(U, np.inf)
    counts = np.zeros(len(cells), dtype=np.int64)
    _cells_pnn(Xo, no, off, kmin, merges, costs, counts)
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
    csum = np.cumsum(costs_sorted := allc[srt])
    limited = False
    if np.isfinite(max_sse):
        w2 = int(np.searchsorted(csum, max_sse, side="right"))
        limited = w2 < want
        want = min(want, w2)
    del costs_sorted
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


def cells_vq(X: np.ndarray, n: np.ndarray, K: int | None, max_sse: float, cell: int,
             step: float = 2.0, min_levels: int = MIN_LEVELS) -> np.ndarray:
    """Labels (U,) int64 of the weighted points ``X`` (U, d) float64 (principal axes),
    ``n`` (U,) weights: :func:`cells_level` repeated on the centroids of the previous
    level, each level dividing the cluster count by at most ``step``, with a fresh
    partition each time, so a merge that a cell boundary blocked at one level can happen
    at the next (the cells of centroids cover ever larger regions). With a target K the
    step is lowered (to no less than 1.1) so that there are at least ``min_levels``
    levels."""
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
        sub, used, limited = cells_level(pts, wts, tgt, budget, cell)
        lab = sub[lab]
        budget -= used
        k = int(sub.max()) + 1
        if k == cur or limited or (K is not None and k <= K) or k == 1:
            break
        pts, wts = weighted_means(pts, wts, sub, k)
    return lab
