"""Exact PNN kernels (the point search and the distance-matrix PNN) against a naive O(N^3)
Ward PNN; Ward cost; monotone merge costs; max_sse; the condensed distances."""

import numpy as np
import pytest

from luxel.compress._pnn import _tri_get, labels_from_merges, pnn, pnn_matrix, tri_distances


def naive_pnn(X, kmin):
    """Obviously correct Ward PNN: every step evaluates all pairs, merges the cheapest
    (first in row-major order on ties) into the smaller slot. Returns (merges, costs)."""
    C = {i: X[i].astype(np.float64) for i in range(len(X))}
    n = {i: 1.0 for i in range(len(X))}
    merges, costs = [], []
    while len(C) > kmin:
        ids = sorted(C)
        P = np.array([C[i] for i in ids])
        w = np.array([n[i] for i in ids])
        d2 = ((P[:, None, :] - P[None, :, :]) ** 2).sum(-1)
        cost = (w[:, None] * w[None, :] / (w[:, None] + w[None, :])) * d2
        np.fill_diagonal(cost, np.inf)
        f = int(np.argmin(cost))
        a, b = ids[f // len(ids)], ids[f % len(ids)]
        a, b = min(a, b), max(a, b)
        merges.append((a, b))
        costs.append(cost.flat[f])
        C[a] = (n[a] * C[a] + n[b] * C[b]) / (n[a] + n[b])
        n[a] += n[b]
        del C[b], n[b]
    return np.array(merges, dtype=np.int64).reshape(-1, 2), np.array(costs)


def sse(X, lab):
    """Total squared error of a partition of X around its cluster means."""
    tot = 0.0
    for k in np.unique(lab):
        x = X[lab == k].astype(np.float64)
        tot += ((x - x.mean(0)) ** 2).sum()
    return tot


def run(X, kmin, parallel=True):
    return pnn(np.array(X, dtype=np.float64), np.ones(len(X)), kmin, parallel=parallel)


@pytest.mark.parametrize("N,d,kmin,seed", [(50, 16, 1, 0), (120, 256, 10, 1),
                                            (300, 8, 30, 2), (200, 32, 50, 3)])
def test_same_merges_as_naive(N, d, kmin, seed):
    X = np.random.default_rng(seed).random((N, d))
    m1, c1 = run(X, kmin)
    m2, c2 = naive_pnn(X, kmin)
    np.testing.assert_array_equal(m1, m2)
    np.testing.assert_allclose(c1, c2, rtol=1e-9, atol=1e-12)
    lab = labels_from_merges(N, m1)
    assert lab.max() + 1 == kmin
    np.testing.assert_allclose(c1.sum(), sse(X, lab), rtol=1e-9)


def test_duplicates_same_costs_and_distortion():
    rng = np.random.default_rng(4)
    base = rng.random((60, 12))
    X = base[rng.integers(0, 60, 180)]  # many exact duplicates: zero-cost ties
    X[::7] += rng.normal(scale=1e-3, size=X[::7].shape)
    for kmin in (1, 20, 45):
        m1, c1 = run(X, kmin, parallel=False)
        m2, c2 = naive_pnn(X, kmin)
        np.testing.assert_allclose(c1, c2, rtol=1e-9, atol=1e-12)
        d1 = sse(X, labels_from_merges(len(X), m1))
        d2 = sse(X, labels_from_merges(len(X), m2))
        np.testing.assert_allclose(d1, d2, rtol=1e-9, atol=1e-12)


def test_ward_cost_is_sse_increase():
    rng = np.random.default_rng(5)
    A, B = rng.random((7, 5)), rng.random((4, 5)) + 0.5
    both = np.vstack([A, B])
    inc = ((both - both.mean(0)) ** 2).sum() - ((A - A.mean(0)) ** 2).sum() \
        - ((B - B.mean(0)) ** 2).sum()
    ward = 7 * 4 / 11 * ((A.mean(0) - B.mean(0)) ** 2).sum()
    np.testing.assert_allclose(inc, ward, rtol=1e-12)
    # the kernel's weighted start reproduces it: two weighted points, one merge
    _, c = pnn(np.array([A.mean(0), B.mean(0)]), np.array([7.0, 4.0]), 1)
    np.testing.assert_allclose(c[0], ward, rtol=1e-12)


def test_monotone_costs_and_labels():
    X = np.random.default_rng(6).random((400, 24))
    m, c = run(X, 1)
    assert len(m) == 399
    assert np.all(np.diff(c) >= -1e-12 * c[1:])
    assert np.all(labels_from_merges(400, m) == 0)
    m, c = run(X, 400)
    assert len(m) == 0


def test_max_sse_stops_before_threshold():
    X = np.random.default_rng(7).random((150, 8))
    _, full = run(X, 1)
    limit = full.cumsum()[100] * 0.999
    _, c = pnn(X.copy(), np.ones(150), 1, max_sse=limit)
    assert len(c) == 100 and c.sum() <= limit


@pytest.mark.parametrize("N,d,kmin,seed", [(50, 16, 1, 0), (120, 256, 10, 1),
                                            (300, 8, 30, 2), (200, 32, 50, 3)])
def test_matrix_same_merges_as_naive(N, d, kmin, seed):
    X = np.random.default_rng(seed).random((N, d))
    m1, c1 = pnn_matrix(X, np.ones(N), kmin)
    m2, c2 = naive_pnn(X, kmin)
    np.testing.assert_array_equal(m1, m2)
    np.testing.assert_allclose(c1, c2, rtol=1e-9, atol=1e-12)


def test_matrix_weighted_duplicates_and_max_sse():
    rng = np.random.default_rng(8)
    X = rng.random((250, 20)) * np.linspace(2, 0.1, 20)
    w = rng.integers(1, 5, 250).astype(np.float64)
    m1, c1 = pnn(X.copy(), w.copy(), 9)
    m2, c2 = pnn_matrix(X, w.copy(), 9)  # weighted: as the distinct textures' counts
    np.testing.assert_array_equal(m1, m2)
    np.testing.assert_allclose(c1, c2, rtol=1e-9)
    limit = c1.cumsum()[150] * 0.999
    _, c3 = pnn_matrix(X, w.copy(), 1, max_sse=limit)
    assert len(c3) == 150 and c3.sum() <= limit
    base = rng.random((40, 12))
    D = base[rng.integers(0, 40, 120)]  # exact duplicates: zero-cost ties
    for kmin in (1, 30):
        m4, c4 = pnn_matrix(D, np.ones(120), kmin)
        _, c5 = naive_pnn(D, kmin)
        np.testing.assert_allclose(c4, c5, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(sse(D, labels_from_merges(120, m4)), c5.sum(),
                                   rtol=1e-9, atol=1e-12)


def test_tri_distances_condensed():
    X = np.random.default_rng(9).random((70, 9)).astype(np.float32) + 10  # far from 0
    T = tri_distances(X, block=16)  # several Gram blocks
    ref = ((X[:, None, :].astype(np.float64) - X[None, :, :]) ** 2).sum(-1)
    for i, j in [(0, 1), (3, 69), (68, 69), (15, 16), (16, 15), (40, 2)]:
        assert _tri_get(T, 70, i, j) == pytest.approx(ref[i, j], rel=1e-9)
    assert len(T) == 70 * 69 // 2 and (T >= 0).all()


def test_matrix_long_run_same_as_point_search():
    # many merges (the live list is compacted several times, the next least cost comes
    # from the update pass), weighted; then with exact duplicates (zero-cost ties, whose
    # order rounding decides: the same costs and distortion)
    rng = np.random.default_rng(10)
    base = rng.random((700, 10)) * np.linspace(2, 0.2, 10)
    w = rng.integers(1, 6, len(base)).astype(np.float64)
    for kmin in (1, 77):
        m1, c1 = pnn(base.copy(), w.copy(), kmin, parallel=False)
        m2, c2 = pnn_matrix(base, w.copy(), kmin)
        np.testing.assert_array_equal(m2, m1)
        np.testing.assert_allclose(c2, c1, rtol=1e-9)
    X = np.vstack([base[:500], base[rng.integers(0, 500, 200)]])
    for kmin in (1, 77):
        m1, c1 = pnn(X.copy(), w.copy(), kmin, parallel=False)
        m2, c2 = pnn_matrix(X, w.copy(), kmin)
        np.testing.assert_allclose(c2, c1, rtol=1e-9, atol=1e-12)
        assert np.all(np.diff(c2) >= -1e-12 * np.abs(c2[1:]))
        r = w.astype(int)
        np.testing.assert_allclose(sse(X.repeat(r, 0), labels_from_merges(len(X), m2).repeat(r)),
                                   c2.sum(), rtol=1e-9, atol=1e-12)
