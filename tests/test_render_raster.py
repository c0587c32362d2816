"""Splatting visibility (``visibility="raster"``, the default) against the ray caster and
the brute-force NumPy ray-sphere oracle: same hits, same depths, in awkward views too."""

import numpy as np
import pytest

import luxel
from luxel.rendering._raster import build_bricks
from luxel.scene import Frame, examples
from tests.naive import ray_spheres


def _both(f, cam, threads=2, ss=1):
    a, ha = luxel.render(f, cam, "phong", visibility="raster", return_hits=True,
                         threads=threads, supersample=ss)
    b, hb = luxel.render(f, cam, "phong", visibility="raycast", return_hits=True,
                         threads=threads, supersample=ss)
    return a, ha, b, hb


def _oracle(f, cam):
    o, d = cam.rays()
    idx, t = ray_spheres(o.reshape(-1, 3), d.reshape(-1, 3), f.positions, f.radii)
    return idx.reshape(cam.height, cam.width), t.reshape(cam.height, cam.width)


def _check(f, cam, min_fg=0.01, agree=0.999):
    a, ha, b, hb = _both(f, cam)
    ref, _ = _oracle(f, cam)
    assert (ref >= 0).mean() >= min_fg
    # Only silhouette pixels, where a ray grazes two spheres, may pick another sphere.
    assert (ha == ref).mean() >= agree
    assert (ha == hb).mean() >= agree
    same = ha == hb
    np.testing.assert_allclose(a[same], b[same], atol=1e-5)


@pytest.mark.parametrize("threads", [1, 2])
def test_cube_matches(threads):
    f = examples.cube4_inserted(3, seed=1)[0]
    cam = luxel.Camera.fit(f, direction=(-1, 1.2, -0.8), width=96, height=72)
    a, ha, b, hb = _both(f, cam, threads)
    ref, _ = _oracle(f, cam)
    assert np.array_equal(ha, hb) and (ha == ref).mean() > 0.998


def test_depth_equals_the_oracle():
    f = examples.cracked_block(12, 10, 8, seed=3)[0]
    cam = luxel.Camera.fit(f, width=80, height=64)
    from luxel.rendering._raster import raster_visibility

    hits = np.empty((64, 80), np.int32)
    depth = np.empty((64, 80))
    raster_visibility(build_bricks(f.positions, f.radii), cam.raster(), hits, depth, 2)
    ref, t = _oracle(f, cam)
    same = (hits == ref) & (ref >= 0)
    assert same.sum() > 0.3 * hits.size and (hits == ref).mean() > 0.998
    np.testing.assert_allclose(depth[same], t[same], rtol=1e-9)
    assert np.isinf(depth[ref < 0]).all()


@pytest.mark.parametrize("name, make", [
    ("gas", lambda: examples.gas(3000, 0.05, seed=2)),
    ("clusters", lambda: examples.clusters(4000, 5, box=150.0, seed=3)),
    ("block", lambda: examples.cracked_block(14, 12, 10, seed=1)),
])
def test_scenes_and_views(name, make):
    f = make()[0]
    _check(f, luxel.Camera.fit(f, width=120, height=90))
    # Wide field of view, non-square, looking straight down.
    _check(f, luxel.Camera.fit(f, direction=(0, 0, -1), fov_y=100, width=150, height=40))


def test_eye_among_the_spheres():
    # Eye inside the brick grid, spheres on every side and behind it, some crossing the
    # plane of the eye: bricks reaching behind the eye take the whole screen.
    f = examples.gas(4000, 0.03, seed=5)[0]
    lo, hi = f.bounds()
    c = 0.5 * (lo + hi)
    d = np.linalg.norm(f.positions - c, axis=1) - f.radii
    assert d.min() > 0  # the eye is outside every sphere
    for target in (c + [1, 0.2, 0.1], c + [0.05, 0, -1], c + [-1, -1, 0.5]):
        _check(f, luxel.Camera(eye=tuple(c), target=tuple(target), fov_y=90, width=96,
                               height=96), min_fg=0.05)


def test_sphere_close_to_the_eye():
    # A big sphere filling most of the view right in front of the eye, one behind it.
    pos = np.array([[0, 3, 0], [0, -3, 0], [0.8, 8, 0.5]], np.float32)
    f = Frame(pos, np.array([2.5, 1.0, 1.0], np.float32))
    _check(f, luxel.Camera(eye=(0, 0, 0), target=(0, 1, 0), fov_y=120, width=64, height=48),
           min_fg=0.4)


def test_supersampled_and_one_sphere():
    f = Frame(np.zeros((1, 3), np.float32), np.ones(1, np.float32))
    cam = luxel.Camera(eye=(0, -5, 1), target=(0, 0, 0), width=40, height=30)
    a, ha, b, hb = _both(f, cam, ss=3)
    np.testing.assert_allclose(a, b, atol=1e-5)


def test_bricks_hold_every_sphere_once():
    f = examples.cracked_block(10, 9, 7, seed=0)[0]
    b = build_bricks(f.positions, f.radii)
    assert np.array_equal(np.sort(b.ids), np.arange(len(f)))
    # The rows are the scene's own float32 numbers, exactly.
    assert b.spheres.dtype == np.float32
    assert np.array_equal(b.spheres[:, :3], f.positions[b.ids])
    assert np.array_equal(b.spheres[:, 3], f.radii[b.ids])
    # Within brick c, octant o (bit 0: x, 1: y, 2: z above the brick's centre) holds rows
    # sub[8c+o]:sub[8c+o+1]; the brick's rows are start[c]:start[c+1].
    assert np.array_equal(b.start, b.sub[::8])
    dims = b.dims
    for c in range(len(b.start) - 1):
        ijk = np.array([c % dims[0], (c // dims[0]) % dims[1], c // (dims[0] * dims[1])])
        centre = b.lo + b.cell * (ijk + 0.5)
        for o in range(8):
            rows = b.spheres[b.sub[8 * c + o]:b.sub[8 * c + o + 1], :3]
            bits = (rows >= centre).astype(int) @ np.array([1, 2, 4]) if len(rows) else rows
            assert np.all(bits == o)
    for c in range(len(b.start) - 1):
        s, e = b.start[c], b.start[c + 1]
        if e > s:
            sp = b.spheres[s:e].astype(np.float64)  # the bounds are float64 sums
            assert (sp[:, :3] - sp[:, 3:] >= b.blo[c] - 1e-12).all()
            assert (sp[:, :3] + sp[:, 3:] <= b.bhi[c] + 1e-12).all()


def test_bad_visibility():
    f = examples.cube4()[0]
    with pytest.raises(luxel.errors.RenderError, match="visibility"):
        luxel.render(f, None, visibility="zbuffer")


def test_returned_hits_are_not_reused_buffers():
    # render() reuses per-thread scratch buffers; what it returns must stay as it was.
    f = examples.cube4_inserted(2, seed=0)[0]
    cam = luxel.Camera.fit(f, width=40, height=30)
    img1, h1 = luxel.render(f, cam, "phong", return_hits=True)
    keep = h1.copy()
    luxel.render(f, cam.replace(eye=tuple(np.array(cam.eye) * 1.5)), "phong", return_hits=True)
    assert np.array_equal(h1, keep)
    # Cached colours are read-only and shared between calls with the same spec.
    a = luxel.render(f, cam, "phong", colors=(0.2, 0.4, 0.6))
    b = luxel.render(f, cam, "phong", colors=[0.2, 0.4, 0.6])
    assert np.array_equal(a, b)


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_binning_in_parallel_keeps_the_serial_result(threads):
    # The bricks are binned in parallel over slabs of the outermost axis (2 per thread, or
    # fewer when there are fewer slabs): any thread count gives the same hits and depths,
    # also with fewer slabs than parts.
    from luxel.rendering._raster import raster_visibility

    for f in (examples.cracked_block(16, 12, 2, seed=1)[0], examples.gas(3000, 0.05, seed=3)[0]):
        cam = luxel.Camera.fit(f, direction=(0.3, -1, -0.6), width=70, height=50)
        b = build_bricks(f.positions, f.radii)
        out = []
        for t in (1, threads):
            hits = np.empty((50, 70), np.int32)
            depth = np.empty((50, 70))
            raster_visibility(b, cam.raster(), hits, depth, t)
            out.append((hits, depth))
        assert np.array_equal(out[0][0], out[1][0])
        assert np.array_equal(out[0][1], out[1][1])


def test_eye_inside_matches_brute_force():
    # Points all over and around a packing with overlaps and mixed radii: the grid-cell
    # search finds a containing sphere exactly when one exists, the first in brick order.
    from luxel.rendering._raster import eye_inside

    rng = np.random.default_rng(4)
    n = 3000
    pos = rng.uniform(0, 10, (n, 3)).astype(np.float32)
    rad = rng.uniform(0.1, 0.9, n).astype(np.float32)
    rad[:5] = 2.5  # a few large ones, several cells across
    b = build_bricks(pos, rad)
    pts = np.concatenate([rng.uniform(-3, 13, (4000, 3)), pos[:50].astype(np.float64),
                          [[1e30, 0, 0], [-1e30, 5, 5], [5, 5, 1e150]]])
    d2 = ((pts[:, None, :] - pos[None].astype(np.float64)) ** 2).sum(-1)
    inside = d2 < rad.astype(np.float64)[None] ** 2
    for p, ins in zip(pts, inside):
        got = eye_inside(b, *p)
        if ins.any():
            assert got >= 0 and ins[got]
            # the first containing sphere in brick order, as a scan of every brick finds it
            rows = np.flatnonzero(ins[b.ids])
            assert got == b.ids[rows[0]]
        else:
            assert got == -1
    empty = build_bricks(np.zeros((0, 3), np.float32), np.zeros(0, np.float32))
    assert eye_inside(empty, 0.0, 0.0, 0.0) == -1


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("shading", ["phong", "phong-shadows"])
def test_fused_phong_equals_the_two_passes(threads, shading):
    # render() splats and shades each band in one kernel (splat_phong): bit for bit the
    # image of raster_visibility then phong_kernel.
    from luxel.rendering import Phong, _phong_kernels, renderer_for
    from luxel.rendering._rays import band_order
    from luxel.rendering._raster import raster_visibility
    from luxel.rendering.colors import resolve_colors

    f = examples.cracked_block(12, 10, 8, seed=5)[0]
    cam = luxel.Camera.fit(f, direction=(-1, 1.3, -0.7), width=97, height=75)
    img, hits = luxel.render(f, cam, shading, threads=threads, return_hits=True,
                             background=(0.1, 0.2, 0.3))
    h2 = np.empty((75, 97), np.int32)
    d2 = np.empty((75, 97))
    ref = np.empty((75, 97, 3), np.float32)
    ph = Phong()
    params = np.array([ph.ambient, ph.diffuse, ph.specular, ph.shininess])
    cols = resolve_colors(f, None, "viridis", None)
    with luxel.config.threads(threads):
        raster_visibility(renderer_for(f).bricks, cam.raster(), h2, d2, threads)
        _phong_kernels.phong_kernel(renderer_for(f).accel, cam.raster(), h2, d2, cols,
                              np.array([0.1, 0.2, 0.3]),
                              {"phong": _phong_kernels.SHADE_PHONG,
                               "phong-shadows": _phong_kernels.SHADE_PHONG_SHADOWS}[shading],
                              params, ph.world_light(cam), band_order(75, threads), 4,
                              ref)
    assert np.array_equal(hits, h2)
    assert 0.2 < (hits >= 0).mean() < 0.9
    assert np.array_equal(img, ref)
