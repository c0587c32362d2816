"""Texels of partly buried particles: what they hold, and how the bake finds it.

A point of a particle's surface inside an overlapping neighbour is *buried*: no renderer ever
shows it. A texel that straddles an intersection curve used to average its buried samples as
0 with its visible ones, so the lookup spread a darkness that no visible point has over the
visible side of every curve (issue 13). Excluding the buried samples from the plain mean is not
enough either: the texel's value then belongs to the centroid of its visible part, which lies
away from the curve, while the bilinear lookup puts it at the texel's centre.

So a texel holding buried samples gets the value that makes the *lookup* fit the visible
samples: the texels T_a of a particle that hold buried samples ("free") minimise

    sum over visible samples s whose bilinear taps touch a free texel of (B(x_s) - f_s)^2
        + lam * sum over the grid's second differences (T_a - 2 T_b + T_c)^2,

with B(x) = sum_a w_a(x) T_a the renderer's bilinear lookup (``_sphere._taps``: clamped in
theta, wrapped in phi), f_s the sample's value, and every other texel fixed at the plain mean of
its samples (so a particle without buried samples bakes the same bits as before). The small
curvature term (squared second differences of the grid along rows and columns) makes the system
definite where the visible samples do not, continuing the values linearly; the result is
clamped at 0, and a free texel that no visible sample looks up (its whole bilinear support is
buried) is 0, as before; a particle with no visible sample stays 0. Solved exactly by a banded Cholesky factorisation of
the normal equations over the free texels, from the samples of their neighbours only
(deterministic: a fixed order of operations). The stored texture stays
(h, w) float32 of T, so compression, the viewer and old stores read it as before.
"""

from __future__ import annotations

import math

import numpy as np

from .._sphere import EQUAL_AREA, ON_SURFACE, _taps, row_z_bounds
from ..config import njit

#: Weight lam of the curvature penalty, the same for every sample count: the fit is the
#: most probable texture under sample noise of a fixed variance and a prior on the curvature,
#: whose balance does not depend on how many samples there are (measured: docs/baking.md).
LAMBDA = 0.5
#: The weight per sample of texel (lam = LAMBDA_PER_SAMPLE x samples per texel) for the
#: default sampling of issue 17 (``luxel.baking.chunks.fit_weight``): LAMBDA at 256 samples.
LAMBDA_PER_SAMPLE = LAMBDA / 256
#: Above this nf x band^2 (free texels times the band's width squared: res 16 stays far below)
#: the banded Cholesky factorisation would cost more than conjugate gradients, which solve to
#: a relative residual of CG_TOLERANCE in at most CG_ITERATIONS steps instead.
CHOLESKY_WORK = 1 << 22
CG_TOLERANCE = 1e-7
CG_ITERATIONS = 1000


@njit
def whole_buried(ndx, ndy, ndz, nr, s, e, r):
    """Does a sphere of radius r lie wholly inside one of its neighbours s..e (centres relative
    to its own)? Then every point of it is buried: its texture is 0 and nothing is traced. A
    coincident duplicate (on the surface to rounding) is not inside."""
    for k in range(s, e):
        d = math.sqrt(ndx[k] * ndx[k] + ndy[k] * ndy[k] + ndz[k] * ndz[k])
        if (d + r) * (d + r) <= (1.0 - ON_SURFACE) * nr[k] * nr[k]:
            return True
    return False


@njit(inline="always")
def _neighbour(a, slot, h, w):
    """Flat offset of the texel at stencil ``slot`` of texel a, or -1 off the grid."""
    i = a // w + slot // 3 - 1
    if i < 0 or i >= h:
        return -1
    j = a % w + slot % 3 - 1
    if j < 0:
        j += w
    elif j >= w:
        j -= w
    return i * w + j


@njit(inline="always")
def _d2(v, a, h, w, along_rows):
    """Second difference of v at texel a along columns (wrapped) or rows (interior only:
    0 at the first and last row)."""
    i = a // w
    j = a % w
    if along_rows:
        if i == 0 or i == h - 1:
            return 0.0
        return v[a - w] - 2.0 * v[a] + v[a + w]
    jl = a - 1 if j > 0 else a + w - 1
    jr = a + 1 if j < w - 1 else a - w + 1
    return v[jl] - 2.0 * v[a] + v[jr]


@njit
def _curvature_at(v, a, h, w):
    """(D^T D v)[a]: D the second differences of the grid along columns (wrapped in phi) and
    along rows (inside the grid), so that v . D^T D v = the sum of their squares."""
    j = a % w
    jl = a - 1 if j > 0 else a + w - 1
    jr = a + 1 if j < w - 1 else a - w + 1
    y = _d2(v, jl, h, w, False) - 2.0 * _d2(v, a, h, w, False) + _d2(v, jr, h, w, False)
    i = a // w
    y -= 2.0 * _d2(v, a, h, w, True)
    if i > 0:
        y += _d2(v, a - w, h, w, True)
    if i < h - 1:
        y += _d2(v, a + w, h, w, True)
    return y


@njit
def sample_texcoord(i, j, h, w, param, u0, u1):
    """Continuous (row, col) of the point of texel (i, j) at (u0, u1) in [0, 1)^2 (the point
    ``_sphere.texel_normal`` places there), as the lookup computes them."""
    zt, zb = row_z_bounds(i, h, param)
    z = min(1.0, max(-1.0, zt + (zb - zt) * u0))
    row = (1.0 - z) * 0.5 * h if param == EQUAL_AREA else math.acos(z) / math.pi * h
    # Inside its own row despite rounding (the sample belongs to texel (i, j)).
    row = min(max(row, i), i + 1.0 - 1e-12)
    return row, j + u1


@njit
def _solve_banded(mcol, mval, diag, b, fl, nf, bw):
    """The free values x (nf,) of M x = b[fl], M in rows of (column, value) pairs."""
    # Solve by a banded Cholesky factorisation: in the order of the flat offsets a free
    # texel's couplings reach at most 2 rows (2w + 2 offsets) away, so the band is narrow and
    # the cost nf x band^2 (exact, and a fixed order of operations). A ridge of 1e-9 of the
    # largest diagonal makes the parts that nothing pins down (no visible sample, no fixed
    # neighbour: linear in the rows) definite; they are 0 after it.
    band = np.zeros((nf, bw + 1))
    dmax = 0.0
    for q in range(nf):
        dmax = max(dmax, diag[q])
        for k in range(34):
            c = mcol[q, k]
            if c >= q:
                band[q, c - q] += mval[q, k]
    ridge = 1e-9 * max(dmax, 1e-300)
    for q in range(nf):
        band[q, 0] += ridge
    # Upper factor U (M = U^T U), in place: band[j, d] = U[j, j + d].
    for j in range(nf):
        k0 = max(0, j - bw)
        acc = band[j, 0]
        for k in range(k0, j):
            u_ = band[k, j - k]
            acc -= u_ * u_
        ujj = math.sqrt(max(acc, ridge))
        band[j, 0] = ujj
        for i in range(j + 1, min(nf, j + bw + 1)):
            acc = band[j, i - j]
            for k in range(max(0, i - bw), j):
                acc -= band[k, j - k] * band[k, i - k]
            band[j, i - j] = acc / ujj
    x = np.empty(nf)
    for i in range(nf):  # U^T y = b
        acc = b[fl[i]]
        for k in range(max(0, i - bw), i):
            acc -= band[k, i - k] * x[k]
        x[i] = acc / band[i, 0]
    for i in range(nf - 1, -1, -1):  # U x = y
        acc = x[i]
        for k in range(i + 1, min(nf, i + bw + 1)):
            acc -= band[i, k - i] * x[k]
        x[i] = acc / band[i, 0]
    return x


@njit
def _solve_cg(mcol, mval, diag, b, fl, nf, t):
    """As :func:`_solve_banded` by conjugate gradients preconditioned by the diagonal, from the
    plain means ``t``: for textures so large that the band would cost more (res >= ~64 with
    hundreds of free texels); stops at a relative residual of ``CG_TOLERANCE``."""
    x = np.empty(nf)
    r_ = np.empty(nf)
    z = np.empty(nf)
    p = np.empty(nf)
    ap = np.empty(nf)
    dinv = np.empty(nf)
    for q in range(nf):
        x[q] = t[fl[q]]
        dinv[q] = 1.0 / diag[q] if diag[q] > 0.0 else 1.0
    _csr_matvec(mcol, mval, x, ap)
    rz = 0.0
    bb = 0.0
    for q in range(nf):
        r_[q] = b[fl[q]] - ap[q]
        z[q] = dinv[q] * r_[q]
        p[q] = z[q]
        rz += r_[q] * z[q]
        bb += b[fl[q]] * b[fl[q]] * dinv[q]
    stop = CG_TOLERANCE * CG_TOLERANCE * max(bb, 1e-300)
    for _ in range(CG_ITERATIONS):
        if rz <= stop:
            break
        _csr_matvec(mcol, mval, p, ap)
        pap = 0.0
        for q in range(nf):
            pap += p[q] * ap[q]
        if pap <= 0.0:
            break
        alpha = rz / pap
        rz2 = 0.0
        for q in range(nf):
            x[q] += alpha * p[q]
            r_[q] -= alpha * ap[q]
            z[q] = dinv[q] * r_[q]
            rz2 += r_[q] * z[q]
        beta = rz2 / rz
        rz = rz2
        for q in range(nf):
            p[q] = z[q] + beta * p[q]
    return x


@njit
def _csr_matvec(mcol, mval, x, y):
    """y = M x for M in rows of (column, value) pairs (column -1: none)."""
    for q in range(mcol.shape[0]):
        acc = 0.0
        for k in range(mcol.shape[1]):
            c = mcol[q, k]
            if c >= 0:
                acc += mval[q, k] * x[c]
        y[q] = acc


@njit
def fit_buried(u, vals, h, w, param, lam, tex):
    """Refit the texels of one particle that hold buried samples (module docstring).

    ``u`` (S, 2): each sample's position (u0, u1) inside its texel (shared by all texels);
    ``vals`` (h, w, S) float32: each sample's value, negative where the sample is buried;
    ``tex`` (h, w) float32: the plain means (of the visible samples; 0 where none),
    overwritten in the free texels. Returns the number of free texels.
    """
    S = vals.shape[2]
    n = h * w
    free = np.zeros(n, np.bool_)
    nf = 0
    for i in range(h):
        for j in range(w):
            for k in range(S):
                if vals[i, j, k] < 0.0:
                    free[i * w + j] = True
                    nf += 1
                    break
    if nf == 0:
        return 0
    fl = np.empty(nf, np.int64)
    q = 0
    for a in range(n):
        if free[a]:
            fl[q] = a
            q += 1
    # Only the samples of texels next to a free one can touch it (taps are 2x2).
    near = np.zeros(n, np.bool_)
    for q in range(nf):
        for sl in range(9):
            c = _neighbour(fl[q], sl, h, w)
            if c >= 0:
                near[c] = True
    t = np.empty(n)
    for a in range(n):
        t[a] = tex[a // w, a % w]
    A = np.zeros((n, 9))
    b = np.zeros(n)
    seen = np.zeros(n, np.bool_)
    o = np.empty(4, np.int64)
    wt = np.empty(4)
    # A sample's row coordinate depends on its row and u0 only: one arccos per (row, sample).
    rows = np.empty((h, S))
    for i in range(h):
        for k in range(S):
            rows[i, k] = sample_texcoord(i, 0, h, w, param, u[k, 0], u[k, 1])[0]
    for i in range(h):
        for j in range(w):
            if not near[i * w + j]:
                continue
            for k in range(S):
                f = vals[i, j, k]
                if f < 0.0:
                    continue
                o[0], o[1], o[2], o[3], wt[0], wt[1], wt[2], wt[3] = _taps(rows[i, k],
                                                                           j + u[k, 1], h, w)
                for q in range(4):
                    seen[o[q]] = True
                if not (free[o[0]] or free[o[1]] or free[o[2]] or free[o[3]]):
                    continue
                r = np.float64(f)
                for q in range(4):
                    if not free[o[q]]:
                        r -= wt[q] * t[o[q]]
                # Taps (i0, j0), (i0, j1), (i1, j0), (i1, j1) with i1 - i0 in {0, 1} and j1 the
                # column after j0 (wrapped): the stencil slot of tap q2 seen from tap q is
                # (row step, column step) + (1, 1), without dividing offsets by w.
                di = 1 if o[2] != o[0] else 0
                for q in range(4):
                    a = o[q]
                    if not free[a]:
                        continue
                    b[a] += wt[q] * r
                    rq = di * (q >> 1)
                    cq = q & 1
                    for q2 in range(4):
                        if free[o[q2]]:
                            A[a, (di * (q2 >> 1) - rq + 1) * 3 + ((q2 & 1) - cq + 1)] += (
                                wt[q] * wt[q2])
    # The curvature term's share of the right-hand side: -lam D^T D (the fixed values).
    fixed = t.copy()
    for q in range(nf):
        fixed[fl[q]] = 0.0
    for q in range(nf):
        a = fl[q]
        b[a] -= lam * _curvature_at(fixed, a, h, w)
    # The operator restricted to the free texels, as rows of (column, value) pairs: 25 for
    # lam D^T D over the 5x5 neighbourhood (it reaches 2 texels along rows and columns), then
    # 9 for the data's 3x3 stencil; columns are positions in ``fl``, -1 for a fixed texel (its
    # share is in b).
    cidx = np.full(n, -1, np.int64)
    for q in range(nf):
        cidx[fl[q]] = q
    mcol = np.full((nf, 34), -1, np.int64)
    mval = np.zeros((nf, 34))
    diag = np.zeros(nf)
    for q in range(nf):
        a = fl[q]
        i = a // w
        j = a % w
        for di in range(-2, 3):
            ii = i + di
            if ii < 0 or ii >= h:
                continue
            for dj in range(-2, 3):
                c = cidx[ii * w + (j + dj) % w]
                if c < 0:
                    continue
                # Along columns (wrapped) the stencil 1 -4 6 -4 1 (aliases, for w < 5, add
                # up in the product); along rows the triples centred on the interior rows.
                v = 0.0
                if di == 0:
                    v = 6.0 if dj == 0 else -4.0 if abs(dj) == 1 else 1.0
                if dj == 0:
                    for m in range(i - 1, i + 2):
                        if 1 <= m <= h - 2 and abs(ii - m) <= 1:
                            v += (1.0 if m != i else -2.0) * (1.0 if ii != m else -2.0)
                if v != 0.0:
                    k2 = (di + 2) * 5 + (dj + 2)
                    mcol[q, k2] = c
                    mval[q, k2] = lam * v
                    if c == q:
                        diag[q] += lam * v
        for sl in range(9):
            c = _neighbour(a, sl, h, w)
            if c >= 0 and cidx[c] >= 0 and A[a, sl] != 0.0:
                mcol[q, 25 + sl] = cidx[c]
                mval[q, 25 + sl] = A[a, sl]
                if cidx[c] == q:
                    diag[q] += A[a, sl]
    bw = 0
    for q in range(nf):
        for k in range(34):
            c = mcol[q, k]
            if c > q and c - q > bw:
                bw = c - q
    if nf * bw * bw <= CHOLESKY_WORK:
        x = _solve_banded(mcol, mval, diag, b, fl, nf, bw)
    else:
        x = _solve_cg(mcol, mval, diag, b, fl, nf, t)
    for q in range(nf):
        a = fl[q]
        # A texel no visible sample looks up lies under the neighbour: 0, as before.
        tex[a // w, a % w] = max(x[q], 0.0) if seen[a] else 0.0
    return nf
