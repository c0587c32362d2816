"""Experiment: the PLT lookup with a normal -> texture-coordinate table instead of arctangents.

Usage::

    .venv/bin/python bench/bench_plt_lut.py STORE [--size 1024] [--lut 512] [--runs 20]

Not a luxel feature: a measured idea for the rendering issue's 3x-over-phong-shadows target.
``plt_raw_kernel`` spends most of its time on the per-pixel geometry (the offset from the
sphere's centre and two polynomial arctangents, ~4 ns each). Here the two arctangents are
replaced by one read of an L x L octahedral table of (row, col) texture coordinates at cell
centres (nearest cell; 8 L^2 bytes, 2 MB at L = 512). Same visibility (splatted once), same
bilinear taps and image writes. Prints the time per shading pass (best of ``--runs``,
interleaved A/B), and the image difference (max and RMS over foreground pixels).
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numba
import numpy as np

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from _common import commit, machine, table  # noqa: E402

import luxel  # noqa: E402
from luxel._sphere import EQUAL_AREA, _taps  # noqa: E402
from luxel.config import njit, pjit, threads  # noqa: E402
from luxel.rendering import renderer_for  # noqa: E402
from luxel.rendering._plt import _angles, _offsets_from_depth, plt_raw_kernel  # noqa: E402
from luxel.rendering._raster import raster_visibility  # noqa: E402
from luxel.rendering._rays import band_order  # noqa: E402
from luxel.rendering.plt import load_plts  # noqa: E402


@njit(inline="always")
def row_offsets(raster, hits, depth, centers, row, cols, a, b, c):
    """The foreground pixels of one image row: their columns to ``cols[:m]`` and the visible
    point's offset from its sphere's centre to ``a, b, c[:m]``; returns m."""
    m = 0
    for col in range(hits.shape[1]):
        if hits[row, col] >= 0:
            cols[m] = col
            m += 1
    _offsets_from_depth(raster, hits, depth, centers, row, cols, m, a, b, c)
    return m


@njit
def _background_row(hits, row, background, image):
    for col in range(hits.shape[1]):
        if hits[row, col] < 0:
            image[row, col, 0] = background[0]
            image[row, col, 1] = background[1]
            image[row, col, 2] = background[2]


@njit
def _row_coords(raster, hits, depth, centers, row, th, tw, param, cols, a, b, c):
    """Texture coordinates of one row's foreground pixels from the depth buffer (the
    renderer's two-pass geometry before session 5's fused kernels)."""
    m = row_offsets(raster, hits, depth, centers, row, cols, a, b, c)
    _angles(m, th, tw, param, a, b, c)
    return m


def build_lut(n: int, th: int, tw: int, param: int) -> np.ndarray:
    """(n*n, 2) float64 (row, col) at the centres of an n x n octahedral map of the sphere."""
    u, v = np.meshgrid((np.arange(n) + 0.5) / n * 2 - 1, (np.arange(n) + 0.5) / n * 2 - 1)
    z = 1 - np.abs(u) - np.abs(v)
    x = np.where(z < 0, (1 - np.abs(v)) * np.sign(u), u)
    y = np.where(z < 0, (1 - np.abs(u)) * np.sign(v), v)
    nrm = np.sqrt(x * x + y * y + z * z)
    x, y, z = x / nrm, y / nrm, z / nrm
    if param == EQUAL_AREA:
        row = (1 - np.clip(z, -1, 1)) / 2 * th
    else:
        row = np.arccos(np.clip(z, -1, 1)) / np.pi * th
    col = np.mod(np.arctan2(y, x), 2 * np.pi) / (2 * np.pi) * tw
    return np.stack([row.ravel(), col.ravel()], axis=1)


@njit
def _row_coords_lut(raster, hits, depth, centers, row, lut, nl, cols, a, b, c):
    m = row_offsets(raster, hits, depth, centers, row, cols, a, b, c)
    half = 0.5 * nl
    for q in range(m):
        x = a[q]
        y = b[q]
        z = c[q]
        inv = 1.0 / (abs(x) + abs(y) + abs(z))
        ou = x * inv
        ov = y * inv
        fu = math.copysign(1.0 - abs(ov), ou)
        fv = math.copysign(1.0 - abs(ou), ov)
        ou = fu if z < 0.0 else ou
        ov = fv if z < 0.0 else ov
        iu = min(int((ou + 1.0) * half), nl - 1)
        iv = min(int((ov + 1.0) * half), nl - 1)
        k = iv * nl + iu
        a[q] = lut[k, 0]
        b[q] = lut[k, 1]
    return m


@pjit
def plt_raw_lut_kernel(raster, hits, depth, centers, colors, background, tex, index, factor,
                       th, tw, lut, nl, bands, band, image):
    h, w = hits.shape
    for bi in numba.prange(bands.shape[0]):
        bb = bands[bi]
        cols = np.empty(w, np.int64)
        rr = np.empty(w)
        cc = np.empty(w)
        sc = np.empty(w)
        for row in range(bb * band, min((bb + 1) * band, h)):
            _background_row(hits, row, background, image)
            m = _row_coords_lut(raster, hits, depth, centers, row, lut, nl, cols, rr, cc, sc)
            for q in range(m):
                col = cols[q]
                i = hits[row, col]
                k = index[i]
                t = 0.0
                if k >= 0:
                    o00, o01, o10, o11, w00, w01, w10, w11 = _taps(rr[q], cc[q], th, tw)
                    t = (w00 * tex[k, o00] + w01 * tex[k, o01] + w10 * tex[k, o10]
                         + w11 * tex[k, o11]) * factor
                image[row, col, 0] = colors[i, 0] * t
                image[row, col, 1] = colors[i, 1] * t
                image[row, col, 2] = colors[i, 2] * t


@pjit
def geometry_only_kernel(raster, hits, depth, centers, th, tw, param, bands, band, image):
    """The lookup's geometry alone (compaction, offsets, arctangents; the row coordinate
    written as the image), to split the shading pass's time."""
    h, w = hits.shape
    bg = np.ones(3, np.float32)
    for bi in numba.prange(bands.shape[0]):
        bb = bands[bi]
        cols = np.empty(w, np.int64)
        rr = np.empty(w)
        cc = np.empty(w)
        sc = np.empty(w)
        for row in range(bb * band, min((bb + 1) * band, h)):
            _background_row(hits, row, bg, image)
            m = _row_coords(raster, hits, depth, centers, row, th, tw, param, cols, rr, cc, sc)
            for q in range(m):
                image[row, cols[q], 0] = rr[q]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("store")
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--lut", default="256,512,1024")
    ap.add_argument("--runs", type=int, default=20)
    a = ap.parse_args()
    st = luxel.open(a.store)
    f = st.scene[0]
    src = load_plts(st)
    cam = luxel.Camera.fit(f, width=a.size, height=a.size)
    raster = cam.raster()
    nt = luxel.config.get_threads()
    hits = np.empty((a.size, a.size), np.int32)
    depth = np.empty((a.size, a.size))
    with threads(nt):
        raster_visibility(renderer_for(f).bricks, raster, hits, depth, nt)
    bands = band_order(a.size, nt)
    cols = np.ones((len(f), 3), np.float32)
    bg = np.ones(3, np.float32)
    img0 = np.empty((a.size, a.size, 3), np.float32)
    fg = hits >= 0
    luts = {int(n): build_lut(int(n), src.res, src.res, src.param) for n in a.lut.split(",")}
    imgs = {n: np.empty_like(img0) for n in luts}

    def base():
        plt_raw_kernel(raster, hits, depth, f.positions, cols, bg, src.tex, src.index,
                       src.factor, src.res, src.res, src.param, bands, 4, img0)

    def lut(n):
        plt_raw_lut_kernel(raster, hits, depth, f.positions, cols, bg, src.tex, src.index,
                           src.factor, src.res, src.res, luts[n], n, bands, 4, imgs[n])

    def geom():
        geometry_only_kernel(raster, hits, depth, f.positions, src.res, src.res, src.param,
                             bands, 4, geo_img)

    geo_img = np.empty_like(img0)
    jobs = [("arctangents (plt_raw_kernel)", base),
            ("geometry only (no taps, no texture, one channel)", geom)] + [
        (f"octahedral table {n}x{n} ({luts[n].nbytes / 2**20:.1f} MB)", lambda n=n: lut(n))
        for n in luts]
    best = {name: math.inf for name, _ in jobs}
    with threads(nt):
        for _, fn in jobs:
            fn()  # compile
        for _ in range(a.runs):
            for name, fn in jobs:
                t0 = time.perf_counter()
                fn()
                best[name] = min(best[name], time.perf_counter() - t0)
    print(f"# bench_plt_lut — {time.strftime('%Y-%m-%d')} — commit {commit()}")
    print(f"# machine: {machine()}; {a.store}: {len(f)} particles, {a.size}x{a.size}, "
          f"{int(fg.sum())} foreground pixels, {nt} threads, best of {a.runs}")
    rows = []
    for name, _ in jobs:
        n = int(name.split("table ")[1].split("x")[0]) if "table" in name else None
        if n is None:
            err = ["-", "-"]
        else:
            d = np.abs(imgs[n][fg] - img0[fg])
            err = [f"{d.max():.4f}", f"{np.sqrt(np.mean(d ** 2)):.5f}"]
        rows.append([name, f"{best[name] * 1e3:.2f}",
                     f"{best[jobs[0][0]] / best[name]:.2f}"] + err)
    print(table(["shading pass", "ms", "speed-up", "max |diff|", "RMS diff"], rows))


if __name__ == "__main__":
    main()
