"""Other texture representations against luxel's VQ and PCA (issue 4): PCA with smarter
coefficient quantisation, PCA per cluster (VQPCA / local PCA), VQ + residual PCA.

    python bench/bench_compress_extra.py [--store PATH] [--subset 100000] [--plot PATH]

Reads ``Store.plts(0)`` of a baked store, keeps the non-black textures (black ones are
exact and nearly free in every representation) and draws a random subset of them
(``--subset 0``: all of them). Every representation is measured like
luxel.compress.metrics: bytes per particle = everything needed to decode / particles,
PSNR with peak 1.0 over all texels, max abs error, from an actual decode of the stored
(quantised) arrays. Prints a Markdown table and writes a rate-distortion plot.
Nothing is written into the store. Fast-VQ results are cached under --cache (keyed by
store, subset and seed) because they take minutes.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

# One BLAS thread: on this shared 2-core machine a multithreaded OpenBLAS made a 256x256
# eigh take 2 s instead of 20 ms (threads spinning against the other jobs).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, table

import luxel
from luxel.compress import pca, vq
from luxel.compress.metrics import error_stats
from luxel.compress.principal import moments, principal_axes
from luxel.config import get_threads

CH = 8192  # rows per chunk of the big GEMMs (memory bound only)


class Row:
    def __init__(self, name, family, nbytes, n, mse, mx, enc, cost, note=""):
        self.name, self.family, self.cost, self.note = name, family, cost, note
        self.bpp = nbytes / n
        self.mse, self.mx, self.enc = mse, mx, enc
        self.psnr = math.inf if mse == 0 else 10 * math.log10(1 / mse)

    def cells(self):
        return [self.name, f"{self.bpp:.2f}", f"{self.psnr:.2f}", f"{self.mx:.3f}",
                f"{self.enc:.1f}", str(self.cost), self.note]


def measured(name, family, x, dec, nbytes, enc, cost, note=""):
    mse, mx = error_stats(x, dec)
    return Row(name, family, nbytes, len(x), mse, mx, enc, cost, note)


# --------------------------------------------------------------------------- helpers

def sqnorms(a):
    return np.einsum("ij,ij->i", a, a)


def assign_nearest(X, C):
    """Index of the nearest row of C (K, D) for every row of X (BLAS distances)."""
    cc = sqnorms(C)
    out = np.empty(len(X), dtype=np.int64)
    for s in range(0, len(X), CH):
        x = X[s:s + CH]
        d = cc[None, :] - 2 * (x @ C.T)
        out[s:s + CH] = np.argmin(d, axis=1)
    return out


def kmeans(X, K, iters, seed):
    """Plain Lloyd k-means (float32 BLAS assignment); empty clusters re-seeded at the
    worst-fitted points. Returns (centroids (K, D) float32, labels)."""
    rng = np.random.default_rng(seed)
    C = X[rng.choice(len(X), K, replace=False)].copy()
    for _ in range(iters):
        lab = assign_nearest(X, C)
        cnt = np.bincount(lab, minlength=K)
        S = np.zeros((K, X.shape[1]))
        for s in range(0, len(X), 65536):  # sums by one-hot GEMM-free bincount per dim
            lb = lab[s:s + 65536]
            S += np.stack([np.bincount(lb, X[s:s + 65536, d], minlength=K)
                           for d in range(X.shape[1])], axis=1)
        empty = np.flatnonzero(cnt == 0)
        C = (S / np.maximum(cnt, 1)[:, None]).astype(np.float32)
        if len(empty):
            err = sqnorms(X - C[lab])
            C[empty] = X[np.argsort(err)[-len(empty):]]
    lab = assign_nearest(X, C)
    return C, lab


def q_uniform(c, bits, lo, hi):
    """Uniform quantiser with 2^bits levels on [lo, hi] (levels at the ends), clipped."""
    L = (1 << bits) - 1
    step = (hi - lo) / L if hi > lo else 1.0
    q = np.clip(np.rint((c - lo) / step), 0, L)
    return lo + q * step


def lloyd_max(v_sorted, lev, iters=60):
    """1-D Lloyd-Max quantiser: Lloyd iterations from the levels ``lev`` (the best clipped
    uniform quantiser, so the MSE can only go down) on sorted samples (cumulative sums)."""
    n = len(v_sorted)
    cs = np.concatenate([[0.0], np.cumsum(v_sorted, dtype=np.float64)])
    lev = np.unique(np.asarray(lev, np.float64))
    for _ in range(iters):
        thr = (lev[1:] + lev[:-1]) / 2
        b = np.concatenate([[0], np.searchsorted(v_sorted, thr), [n]])
        cnt = np.diff(b)
        ok = cnt > 0
        new = lev.copy()
        new[ok] = (cs[b[1:]] - cs[b[:-1]])[ok] / cnt[ok]
        if np.allclose(new, lev, rtol=0, atol=1e-9):
            lev = new
            break
        lev = new
    return lev.astype(np.float32)


def q_levels(c, lev):
    thr = (lev[1:] + lev[:-1]) / 2
    return lev[np.searchsorted(thr, c)]


# --------------------------------------------------------------------------- baselines

def baselines(x, a, rows):
    N = len(x)
    for k in range(1, 25):
        for coefs in (("uint8", "float16") if k in (4, 8, 16) else ("uint8",)):
            p = pca(x, k=k, coefficients=coefs)
            m = p.metrics
            r = Row(f"PCA {k} ({coefs})", "PCA uint8" if coefs == "uint8" else "PCA float16",
                    m.bytes_per_particle * N, N, m.mse, m.max_abs_error, m.encode_s, k,
                    "luxel.compress.pca")
            r.show = k in (4, 8, 16) or k in (2, 6, 12)
            rows.append(r)
    key = f"{Path(a.store).name}-{N}-{a.seed}"
    a.cache.mkdir(parents=True, exist_ok=True)
    for ratio in a.vq_ratios:
        f = a.cache / f"vq{ratio:g}-{key}.npz"
        if f.exists():
            d = np.load(f)
            enc = float(d["encode_s"])
            from luxel.compress import VQ
            v = VQ.from_arrays({k2: d[k2] for k2 in ("codebook", "index", "zero_code", "scale")})
        else:
            t0 = time.perf_counter()
            v = vq(x, ratio=ratio, method="fast", codebook="uint8")
            enc = time.perf_counter() - t0
            np.savez(f, encode_s=enc, **v.to_arrays())
        r = measured(f"VQ fast {ratio:g}:1 (K={v.size})", "VQ", x, v.decode(), v.nbytes, enc,
                     0, "luxel.compress.vq, uint8 codebook")
        r.show = True
        r.vq = v
        rows.append(r)
        print(f"  {r.name}: {r.bpp:.2f} B, {r.psnr:.2f} dB ({enc:.0f} s)", flush=True)


# --------------------------------------------------------------------------- 1. bit allocation

def pca_bitalloc(x, rows, kmax=24, bmax=8):
    """Global PCA, per-component quantisers at b = 0..bmax bits, optimal allocation (DP)
    of a per-particle bit budget over the first k components. Distortion is additive
    over components (orthonormal basis), so per-component tables give the exact MSE;
    the chosen points are then decoded for real."""
    t0 = time.perf_counter()
    N, D = len(x), x.shape[1] * x.shape[2]
    flat = x.reshape(N, D)
    mean, cov, _ = moments(flat)
    _, V = principal_axes(cov)
    E = np.ascontiguousarray(V[:, :kmax].T, dtype=np.float32)
    m32 = mean.astype(np.float32)
    C = np.empty((N, kmax), np.float32)
    for s in range(0, N, 65536):
        C[s:s + 65536] = (flat[s:s + 65536] - m32) @ E.T
    resid_all = float(sqnorms((flat - m32).astype(np.float64)).sum())  # = sum over all comps
    t_fit = time.perf_counter() - t0
    # per-component distortion tables (sum of squared error over particles)
    kinds = ("minmax", "clip", "lloyd")
    Dt = {kd: np.zeros((kmax, bmax + 1)) for kd in kinds}
    params = {kd: {} for kd in kinds}
    tq = time.perf_counter()
    for i in range(kmax):
        c = C[:, i].astype(np.float64)
        cs = np.sort(c)
        for kd in kinds:
            Dt[kd][i, 0] = float((c * c).sum())
        for b in range(1, bmax + 1):
            lo, hi = cs[0], cs[-1]
            Dt["minmax"][i, b] = float(((c - q_uniform(c, b, lo, hi)) ** 2).sum())
            params["minmax"][i, b] = (lo, hi)
            best = None
            for p in (0, 1e-5, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 0.1):
                l2, h2 = np.quantile(cs, p), np.quantile(cs, 1 - p)
                e = float(((c - q_uniform(c, b, l2, h2)) ** 2).sum())
                if best is None or e < best[0]:
                    best = (e, l2, h2)
            Dt["clip"][i, b] = best[0]
            params["clip"][i, b] = best[1:]
            L = (1 << b) - 1
            lev = lloyd_max(cs, best[1] + np.arange(L + 1) * ((best[2] - best[1]) / L))
            Dt["lloyd"][i, b] = float(((c - q_levels(c, lev)) ** 2).sum())
            params["lloyd"][i, b] = lev
    t_q = time.perf_counter() - tq
    print(f"  bit allocation tables: PCA fit {t_fit:.1f} s, quantisers {t_q:.1f} s", flush=True)
    base_over = mean.size * 4  # mean float32

    def alloc(kd, k, B):
        """min sum_i D_i(b_i) over the first k components, sum b_i = B (DP)."""
        Dk = Dt[kd][:k]
        INF = np.inf
        best = np.full(B + 1, INF)
        best[0] = 0.0
        choice = np.zeros((k, B + 1), np.int64)
        for i in range(k):
            nb = np.full(B + 1, INF)
            for b in range(min(bmax, B) + 1):
                cand = np.full(B + 1, INF)
                cand[b:] = best[:B + 1 - b] + Dk[i, b]
                better = cand < nb
                nb[better] = cand[better]
                choice[i, better] = b
            best = nb
        bits = np.zeros(k, np.int64)
        rem = B
        for i in range(k - 1, -1, -1):
            bits[i] = choice[i, rem]
            rem -= bits[i]
        trunc = resid_all - float(Dt[kd][:k, 0].sum())  # components >= k, dropped
        return bits, (best[B] + trunc) / (N * D)

    def over(kd, bits):
        nb = base_over
        for i, b in enumerate(bits):
            if b == 0:
                continue
            nb += D * 4  # basis texture float32
            nb += 4 * (1 << b) if kd == "lloyd" else 8  # levels / (lo, hi)
        return nb

    curves = {}
    for kd in kinds:
        for k in (4, 6, 8, 16, 24):
            pts = []
            for B in range(4, bmax * k + 1, 4):
                bits, mse = alloc(kd, k, B)
                pts.append((B / 8 + over(kd, bits) / N, 10 * math.log10(1 / mse), bits))
            curves[kd, k] = pts

    def decode(kd, bits):
        k = len(bits)
        rec = np.tile(m32, (N, 1))
        for i in range(k):
            b = int(bits[i])
            if b == 0:
                continue
            c = C[:, i]
            if kd == "lloyd":
                ch = q_levels(c, params[kd][i, b])
            else:
                lo, hi = params[kd][i, b]
                ch = q_uniform(c.astype(np.float64), b, lo, hi).astype(np.float32)
            rec += ch[:, None] * E[i][None, :]
        return rec.reshape(x.shape)

    for kd, k, B in (("lloyd", 24, 16), ("lloyd", 24, 24), ("lloyd", 24, 32),
                     ("lloyd", 6, 16), ("lloyd", 6, 24), ("lloyd", 6, 32), ("clip", 6, 24),
                     ("lloyd", 8, 24), ("lloyd", 8, 32), ("clip", 8, 32),
                     ("minmax", 8, 64), ("clip", 8, 64), ("lloyd", 8, 64),
                     ("lloyd", 4, 24), ("lloyd", 8, 40), ("lloyd", 8, 48), ("lloyd", 12, 64),
                     ("lloyd", 16, 64), ("lloyd", 16, 96), ("lloyd", 16, 128), ("lloyd", 24, 128),
                     ("clip", 16, 96), ("lloyd", 24, 160)):
        t1 = time.perf_counter()
        bits, mse_pred = alloc(kd, k, B)
        dec = decode(kd, bits)
        enc = t_fit + t_q / 3 + time.perf_counter() - t1
        kk = int((bits > 0).sum())
        r = measured(f"PCA {k} {kd}, {B} bits", f"PCA-BA {kd}", x, dec,
                     B / 8 * N + over(kd, bits), enc, kk,
                     "bits " + "/".join(str(int(b)) for b in bits if b))
        r.show = True
        r.pred = 10 * math.log10(1 / mse_pred)
        rows.append(r)
        print(f"  {r.name}: {r.bpp:.2f} B, {r.psnr:.2f} dB (DP {r.pred:.2f}) {r.note}", flush=True)
    return curves


# --------------------------------------------------------------------------- 2. local PCA

def local_pca_fit(X, lab, K, k):
    D = X.shape[1]
    means = np.zeros((K, D), np.float32)
    bases = np.zeros((K, k, D), np.float32)
    order = np.argsort(lab, kind="stable")
    bnd = np.searchsorted(lab[order], np.arange(K + 1))
    for c in range(K):
        r = X[order[bnd[c]:bnd[c + 1]]]
        if len(r) == 0:
            continue
        mu = r.mean(axis=0, dtype=np.float64)
        y = (r - mu.astype(np.float32))
        cov = (y.T @ y).astype(np.float64) / len(r)
        _, V = principal_axes((cov + cov.T) / 2)
        means[c] = mu
        bases[c] = V[:, :k].T
    return means, bases


def local_pca_assign(X, means, bases):
    """Cluster of least reconstruction error ||x - mu_c||^2 - ||B_c (x - mu_c)||^2."""
    K, k, D = bases.shape
    mm = sqnorms(means)
    Bf = bases.reshape(K * k, D)
    mb = np.einsum("kjd,kd->kj", bases, means)
    out = np.empty(len(X), np.int64)
    err = np.empty(len(X), np.float64)
    for s in range(0, len(X), CH):
        x = X[s:s + CH]
        d = mm[None, :] - 2 * (x @ means.T)
        p = (x @ Bf.T).reshape(len(x), K, k) - mb[None]
        d -= np.einsum("nkj,nkj->nk", p, p)
        out[s:s + CH] = np.argmin(d, axis=1)
        err[s:s + CH] = d[np.arange(len(x)), out[s:s + CH]]
    return out, err


def store_bases(means, bases, store):
    """Stored (dequantised) cluster means and bases and their bytes: 'float16', or
    'int8' = means as uint8 codes with one scale (like the VQ codebook) and basis
    vectors as int8 with one float32 scale each."""
    K, k, D = bases.shape
    if store == "float16":
        return (means.astype(np.float16).astype(np.float32),
                bases.astype(np.float16).astype(np.float32), K * (k + 1) * D * 2)
    sm = max(1.0, float(means.max())) / 255
    mq = np.clip(np.rint(means / sm), 0, 255).astype(np.float32) * np.float32(sm)
    sb = np.abs(bases).max(axis=2, keepdims=True) / 127
    sb = np.where(sb > 0, sb, 1).astype(np.float32)
    bq = np.clip(np.rint(bases / sb), -127, 127).astype(np.float32) * sb
    return mq, bq, K * D + 4 + K * k * D + K * k * 4


def local_pca(x, rows, km_cache, Ks=(16, 64, 256), ks=(2, 3, 4, 6, 8), iters=4, seed=0,
              coef_bits=(6, 5, 4)):
    N = len(x)
    X = x.reshape(N, -1)
    curves = {}
    for K in Ks:
        t0 = time.perf_counter()
        C, lab0 = kmeans(X, K, 12, seed)
        t_km = time.perf_counter() - t0
        km_cache[K] = (C, lab0, t_km)
        print(f"  k-means K={K}: {t_km:.1f} s", flush=True)
        pts = {}
        for k in ks:
            t1 = time.perf_counter()
            lab = lab0
            for it in range(iters):
                means, bases = local_pca_fit(X, lab, K, k)
                lab, _ = local_pca_assign(X, means, bases)
            means, bases = local_pca_fit(X, lab, K, k)
            # stored form: means and bases in base_dtype, coefficients uint8 per
            # (cluster, component) [lo, hi]
            t_fit = time.perf_counter() - t1
            for store in ("int8", "float16"):
                t2 = time.perf_counter()
                mq, bq, base_bytes = store_bases(means, bases, store)
                lab_s, _ = local_pca_assign(X, mq, bq)
                coef = np.empty((N, k), np.float32)
                for s in range(0, N, CH):
                    li = lab_s[s:s + CH]
                    coef[s:s + CH] = np.einsum("nd,nkd->nk", X[s:s + CH] - mq[li], bq[li])
                lo = np.full((K, k), np.inf, np.float32)
                hi = np.full((K, k), -np.inf, np.float32)
                np.minimum.at(lo, lab_s, coef)
                np.maximum.at(hi, lab_s, coef)
                lo = np.where(np.isfinite(lo), lo, 0).astype(np.float32)
                hi = np.where(hi > lo, hi, lo + 1).astype(np.float32)
                step = (hi - lo) / 255
                q = np.clip(np.rint((coef - lo[lab_s]) / step[lab_s]), 0, 255).astype(np.uint8)
                enc = t_km + t_fit + time.perf_counter() - t2
                dec = np.empty_like(X)
                for s in range(0, N, CH):
                    li = lab_s[s:s + CH]
                    ch = lo[li] + q[s:s + CH].astype(np.float32) * step[li]
                    dec[s:s + CH] = mq[li] + np.einsum("nk,nkd->nd", ch, bq[li])
                idx_bytes = 1 if K <= 256 else 2
                nbytes = N * (idx_bytes + k) + base_bytes + K * k * 8
                r = measured(f"local PCA K={K} k={k} ({store} bases)", f"local PCA {store}", x,
                             dec.reshape(x.shape), nbytes, enc, k,
                             f"{iters} iters; index {idx_bytes} B + {k} B uint8 coefs")
                r.show = store == "int8" or k == 4
                r.K = K
                rows.append(r)
                pts.setdefault(store, []).append((r.bpp, r.psnr))
                print(f"  {r.name}: {r.bpp:.2f} B, {r.psnr:.2f} dB, max {r.mx:.3f} "
                      f"(fit {t_fit:.1f} s, store {time.perf_counter() - t2:.1f} s)", flush=True)
                if store != "int8":
                    continue
                # fewer bits per coefficient (uniform on the same per-(cluster, component)
                # range, 2^b levels; records of 8 + k b bits, packed)
                for b in coef_bits:
                    L = (1 << b) - 1
                    stp = (hi - lo) / L
                    qb = np.clip(np.rint((coef - lo[lab_s]) / stp[lab_s]), 0, L)
                    for s in range(0, N, CH):
                        li = lab_s[s:s + CH]
                        ch = lo[li] + qb[s:s + CH].astype(np.float32) * stp[li]
                        dec[s:s + CH] = mq[li] + np.einsum("nk,nkd->nd", ch, bq[li])
                    nb = N * (idx_bytes + k * b / 8) + base_bytes + K * k * 8
                    r = measured(f"local PCA K={K} k={k} ({store} bases, {b}-bit coefs)",
                                 f"local PCA {store} {b}-bit", x, dec.reshape(x.shape), nb,
                                 enc, k, f"{iters} iters; index {idx_bytes} B + {k}x{b} bits")
                    r.show = True
                    r.K = K
                    rows.append(r)
                    pts.setdefault(f"{store} {b}-bit", []).append((r.bpp, r.psnr))
                    print(f"  {r.name}: {r.bpp:.2f} B, {r.psnr:.2f} dB, max {r.mx:.3f}",
                          flush=True)
        curves[K] = pts
    return curves


# --------------------------------------------------------------------------- 3. VQ + residual PCA

def vq_residual(x, rows, books, ks=(2, 4, 8)):
    """Codeword (uint8 codebook) + uncentred global PCA of the residual, uint8 coefs."""
    N = len(x)
    X = x.reshape(N, -1)
    D = X.shape[1]
    curves = {}
    for name, (cb_u8, scale, lab, t_cb, idx_bytes) in books.items():
        t0 = time.perf_counter()
        cw = cb_u8.astype(np.float32) * np.float32(scale)
        R = X - cw[lab]
        G = (R.T @ R).astype(np.float64) / N
        _, V = principal_axes((G + G.T) / 2)
        t_fit = time.perf_counter() - t0
        K = len(cb_u8)
        if idx_bytes == 1:  # the codebook alone: VQ with a one-byte index (K <= 256)
            r = measured(f"VQ {name} alone (uint8 index)", "VQ k-means", x,
                         cw[lab].reshape(x.shape), N + K * D + 4, t_cb, 0,
                         "k-means codebook, uint8 codewords")
            r.show = True
            rows.append(r)
            print(f"  {r.name}: {r.bpp:.2f} B, {r.psnr:.2f} dB", flush=True)
        pts = []
        for k in ks:
            t1 = time.perf_counter()
            E = np.ascontiguousarray(V[:, :k].T, np.float32)
            c = R @ E.T
            lo, hi = c.min(0), c.max(0)
            hi = np.where(hi > lo, hi, lo + 1)
            step = (hi - lo) / 255
            q = np.clip(np.rint((c - lo) / step), 0, 255)
            dec = cw[lab] + (lo + q * step) @ E
            nbytes = N * (idx_bytes + k) + K * D + 4 + k * D * 4 + 8 * k
            r = measured(f"VQ {name} + residual PCA {k}", "VQ+residual PCA", x,
                         dec.reshape(x.shape), nbytes,
                         t_cb + t_fit + time.perf_counter() - t1, k, "")
            r.show = True
            rows.append(r)
            pts.append((r.bpp, r.psnr))
            print(f"  {r.name}: {r.bpp:.2f} B, {r.psnr:.2f} dB", flush=True)
        curves[name] = pts
    return curves


# --------------------------------------------------------------------------- main

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", default="/tmp/t3/cb90x90x64_ao.zarr")
    ap.add_argument("--subset", type=int, default=100_000,
                    help="random non-black textures (0: all non-black)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--vq-ratios", default="16,32,64,128")
    ap.add_argument("--local-K", default="16,64,256")
    ap.add_argument("--local-k", default="2,3,4,6,8")
    ap.add_argument("--skip", default="", help="comma list of: bitalloc,local,resid")
    ap.add_argument("--cache", type=Path, default=Path("/tmp/bench_compress_extra_cache"))
    ap.add_argument("--plot", type=Path, default=Path("docs/compress_extra.png"))
    ap.add_argument("--json", type=Path, default=None, help="also write the rows as JSON")
    a = ap.parse_args(argv)
    a.vq_ratios = [float(r) for r in a.vq_ratios.split(",") if r]
    skip = set(a.skip.split(","))
    T0 = time.perf_counter()
    st = luxel.open(a.store)
    baked = st.plts(0)
    tex, bp = baked.textures, baked.params
    flat = tex.reshape(len(tex), -1)
    nz = np.flatnonzero(flat.any(axis=1))
    rng = np.random.default_rng(a.seed)
    sel = nz if a.subset <= 0 or a.subset >= len(nz) else np.sort(
        rng.choice(nz, a.subset, replace=False))
    x = np.ascontiguousarray(tex[sel])
    del tex, flat
    N = len(x)
    print(f"# bench_compress_extra: {a.store} frame 0 ({bp.get('model')}, {bp.get('samples')} "
          f"samples): {N} of {len(nz)} non-black textures (seed {a.seed}); {machine()}; "
          f"{get_threads()} threads\n", flush=True)
    rows: list[Row] = []
    t = time.perf_counter()
    baselines(x, a, rows)
    print(f"baselines {time.perf_counter() - t:.0f} s", flush=True)
    ba = {}
    if "bitalloc" not in skip:
        t = time.perf_counter()
        ba = pca_bitalloc(x, rows)
        print(f"bit allocation {time.perf_counter() - t:.0f} s", flush=True)
    km = {}
    lp = {}
    if "local" not in skip:
        t = time.perf_counter()
        lp = local_pca(x, rows, km, Ks=[int(s) for s in a.local_K.split(",")],
                       ks=[int(s) for s in a.local_k.split(",")], seed=a.seed)
        print(f"local PCA {time.perf_counter() - t:.0f} s", flush=True)
    if "resid" not in skip:
        t = time.perf_counter()
        books = {}
        for K in sorted(km):
            if K <= 256:
                C, _lab, tk = km[K]
                sc = max(1.0, float(C.max())) / 255
                cu = np.clip(np.rint(C / sc), 0, 255).astype(np.uint8)
                books[f"k-means K={K}"] = (cu, sc, assign_nearest(x.reshape(N, -1),
                                                                  cu * np.float32(sc)), tk, 1)
        for r in rows:
            if getattr(r, "vq", None) is not None:
                v = r.vq
                books[f"fast K={v.size}"] = (v.codebook.reshape(v.size, -1), v.scale,
                                             v.index.astype(np.int64), r.enc,
                                             v.index.itemsize)
        vq_residual(x, rows, books)
        print(f"VQ + residual {time.perf_counter() - t:.0f} s", flush=True)

    print()
    print(table(["representation", "B/particle", "PSNR dB", "max err", "encode s",
                 "decode terms", "note"], [r.cells() for r in rows if getattr(r, "show", True)]))
    print("\n(decode terms: textures combined per tap, besides a VQ-style lookup; VQ = 0)")
    print(f"total {time.perf_counter() - T0:.0f} s")
    if a.json:
        a.json.write_text(json.dumps([{"name": r.name, "family": r.family, "bpp": r.bpp,
                                       "psnr": r.psnr, "max": r.mx, "encode_s": r.enc,
                                       "terms": r.cost} for r in rows], indent=1))
    plot(a, N, rows, ba, lp)


def plot(a, N, rows, ba, lp):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5.5), dpi=120)
    pu = [r for r in rows if r.family == "PCA uint8"]
    ax.plot([r.bpp for r in pu], [r.psnr for r in pu], "o-", color="C0", ms=3,
            label="PCA uint8, k = 1..24 (luxel)")
    for r in pu:
        if r.cost in (4, 8, 16):
            ax.annotate(f"{r.cost}", (r.bpp, r.psnr), fontsize=7, color="C0")
    pf = [r for r in rows if r.family == "PCA float16"]
    ax.plot([r.bpp for r in pf], [r.psnr for r in pf], "s", color="C0", mfc="none",
            label="PCA float16 k = 4, 8, 16 (luxel)")
    v = [r for r in rows if r.family == "VQ"]
    ax.plot([r.bpp for r in v], [r.psnr for r in v], "D-", color="k", label="VQ fast (luxel)")
    for (kd, k), pts in ba.items():
        if kd == "lloyd":
            ax.plot([p[0] for p in pts], [p[1] for p in pts], "-", lw=1,
                    color={4: "C1", 6: "olive", 8: "C2", 16: "C3", 24: "C4"}[k],
                    label=f"PCA <= {k} terms, Lloyd-Max, DP bit allocation")
    for i, (K, d) in enumerate(lp.items()):
        for store, sty in (("int8", "^-"), ("int8 5-bit", "^:")):
            pts = d.get(store, [])
            ax.plot([p[0] for p in pts], [p[1] for p in pts], sty, ms=4, color=f"C{5 + i}",
                    mfc=None if store == "int8" else "none",
                    label=f"local PCA K={K}, k = 2..8, int8 bases, "
                          f"{'8' if store == 'int8' else '5'}-bit coefs")
    vk = [r for r in rows if r.family == "VQ k-means"]
    ax.plot([r.bpp for r in vk], [r.psnr for r in vk], "D:", color="0.5", mfc="none",
            label="VQ k-means K = 16, 64, 256 (1-byte index)")
    vr = [r for r in rows if r.family == "VQ+residual PCA"]
    ax.plot([r.bpp for r in vr], [r.psnr for r in vr], "x", color="C9",
            label="VQ + residual PCA k = 2, 4, 8")
    ax.set_xscale("log")
    ax.set_xlim(0.9, 40)
    ax.set_xlabel("bytes per particle (everything needed to decode)")
    ax.set_ylabel("PSNR dB (peak 1.0)")
    ax.set_title(f"Rate-distortion, {N} non-black AO textures ({Path(a.store).name})", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=6.5, loc="lower right")
    fig.tight_layout()
    a.plot.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.plot)
    print(f"plot: {a.plot}")


if __name__ == "__main__":
    main()
