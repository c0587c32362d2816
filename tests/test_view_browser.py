"""The viewer in a real browser: Playwright driving Debian's Chromium headless.

WebGL runs on Mesa's llvmpipe (``--use-gl=angle --use-angle=gl-egl``), a software GPU, so
the images here are what a real GPU computes, up to filtering precision. What is checked:
the page loads a store and draws; the WebGL ``plt`` image (raw, cull, VQ, PCA; lat-long and
equal-area textures) matches ``luxel.render``'s for the same camera over the foreground;
``phong`` matches too, ``phong-shadows`` darkens where the CPU's shadow rays do; switching
modes, frames and colours changes the image as it should; the server-side mode streams the
CPU renderer's frames; the URL carries the camera; the screenshot button saves a PNG; two
tabs at once work.

Skipped, with the reason, where Chromium (``/usr/bin/chromium``) or Playwright is missing;
``.ci/run`` installs Chromium with apt-get.
"""

from __future__ import annotations

import base64
import io
import json
from pathlib import Path

import numpy as np
import pytest

import luxel

CHROMIUM = "/usr/bin/chromium"
if not Path(CHROMIUM).exists():
    pytest.skip(f"browser tests skipped: no Chromium at {CHROMIUM} (apt-get install chromium; "
                ".ci/run does it)", allow_module_level=True)
sync_api = pytest.importorskip("playwright.sync_api", reason="browser tests skipped: Playwright "
                               "is not installed (pip install -e '.[test]')")

from luxel.rendering import to_srgb8  # noqa: E402
from luxel.view import ViewServer  # noqa: E402

from .test_view_server import build_store  # noqa: E402

#: Chromium on a closed network, headless; WebGL through ANGLE on Mesa's llvmpipe.
FLAGS = ["--no-sandbox", "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--use-gl=angle",
         "--use-angle=gl-egl", "--ignore-gpu-blocklist"]
W, H = 200, 160
CAM = {"eye": [24.0, -31.0, 22.0], "target": [0.0, 0.0, -1.0], "up": [0.0, 0.0, 1.0], "fov": 30.0}
pytestmark = pytest.mark.timeout(300)


@pytest.fixture(scope="session")
def store_path(tmp_path_factory) -> Path:
    return build_store(tmp_path_factory.getbasetemp())


@pytest.fixture(scope="session")
def server(store_path):
    with ViewServer(store_path) as srv:
        yield srv


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    # Module scope: Playwright's sync API allows one live instance per thread, and other
    # browser test modules start their own.
    with sync_api.sync_playwright() as p:
        # A fresh profile per module: no state from elsewhere, nothing left behind.
        ctx = p.chromium.launch_persistent_context(
            str(tmp_path_factory.mktemp("chromium-profile")), executable_path=CHROMIUM,
            headless=True, args=FLAGS, accept_downloads=True)
        yield ctx
        ctx.close()


@pytest.fixture(scope="module")
def page(browser, server):
    pg = browser.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    pg.goto(server.url + f"?render=client&size={W}x{H}")
    pg.evaluate("window.luxel.ready")
    err = pg.evaluate("window.luxel.info()")["glError"]
    if err and "WebGL2 is not available" in err:
        # This Chromium has no WebGL2 at all (a shader error is not skipped: it fails).
        pytest.skip(f"browser tests skipped: {err} in {CHROMIUM} with {' '.join(FLAGS[-3:])}")
    pg.errors = errors
    yield pg
    pg.close()


def decode(data_url: str) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(base64.b64decode(data_url.split(",", 1)[1])))
                      .convert("RGB"))


def shoot(page, **state) -> np.ndarray:
    page.evaluate(f"window.luxel.set({json.dumps(state)})")
    return decode(page.evaluate("window.luxel.snapshot()"))


def cpu(store, shading="plt", frame=0, plts="raw", **kw):
    cam = luxel.Camera(CAM["eye"], CAM["target"], CAM["up"], CAM["fov"], W, H)
    img, hits = luxel.render(store, cam, shading, frame=frame,
                             plts=plts if shading == "plt" else None, return_hits=True, **kw)
    return to_srgb8(img), hits >= 0


def compare(gl: np.ndarray, ref: np.ndarray, fg: np.ndarray) -> dict:
    """Per-pixel max-over-channels difference in 8-bit sRGB levels, over the foreground."""
    glfg = (gl != 255).any(axis=2)
    both = fg & glfg
    d = np.abs(gl.astype(int) - ref.astype(int)).max(axis=2)[both]
    return {"mask_mismatch": float((fg ^ glfg).mean()), "mean": float(d.mean()),
            "p99": float(np.percentile(d, 99)), "frac_gt4": float((d > 4).mean()),
            "foreground": float(fg.mean())}


def test_page_loads_store_and_draws(page, store_path):
    info = page.evaluate("window.luxel.info()")
    assert "llvmpipe" in info["renderer"] or info["renderer"], info
    assert info["render"] == "client" and info["glError"] is None
    assert page.is_visible("#gl") and not page.is_visible("#remote")
    img = shoot(page, mode="plt", rep="raw", frame=0, camera=CAM)
    assert img.shape == (H, W, 3)
    fg = (img != 255).any(axis=2).mean()
    assert 0.25 < fg < 0.95, fg
    n = luxel.open(store_path).frame_n(0)
    assert page.inner_text("#count") == f"{n:,} particles"
    assert page.errors == []


@pytest.mark.parametrize("rep", ["raw", "cull", "vq4", "pca8", "pca5-f16"])
def test_webgl_plt_matches_cpu_renderer(page, store_path, rep):
    """Tolerance: silhouettes agree to <0.5% of pixels; over the foreground the mean
    difference is < 0.6 of an 8-bit sRGB level and 99% of pixels are within 2 levels
    (hardware bilinear weights have 8 fractional bits; PCA's mean and basis are float16)."""
    st = luxel.open(store_path)
    gl = shoot(page, mode="plt", rep=rep, frame=0, camera=CAM)
    ref, fg = cpu(st, "plt", plts=rep)
    c = compare(gl, ref, fg)
    assert c["mask_mismatch"] < 0.005, c
    assert c["mean"] < 0.6 and c["p99"] <= 2 and c["frac_gt4"] < 0.002, c


def test_webgl_plt_equal_area_matches_cpu_renderer(browser, tmp_path_factory):
    path = build_store(tmp_path_factory.getbasetemp(), "equal-area")
    st = luxel.open(path)
    assert st.plt_status(0)["params"]["parametrization"] == "equal-area"
    assert st.plt_status(0)["dtype"] == "float16"  # an R16F atlas
    with ViewServer(st) as srv:
        pg = browser.new_page()
        pg.goto(srv.url + f"?render=client&size={W}x{H}")
        pg.evaluate("window.luxel.ready")
        gl = shoot(pg, mode="plt", rep="raw", camera=CAM)
        pg.close()
    ref, fg = cpu(st, "plt")
    c = compare(gl, ref, fg)
    assert c["mask_mismatch"] < 0.005 and c["mean"] < 0.6 and c["p99"] <= 2, c
    # Read as lat-long, the same textures would land elsewhere: the parametrization matters.
    from luxel.rendering import plt_source

    wrong, _ = cpu(st, "plt", plts=plt_source(st.plts(0).textures, parametrization="latlong"))
    assert compare(gl, wrong, fg)["mean"] > 3 * c["mean"] + 0.5


def test_modes_match_and_differ_as_they_should(page, store_path):
    st = luxel.open(store_path)
    plt = shoot(page, mode="plt", rep="raw", frame=0, camera=CAM)
    phong = shoot(page, mode="phong", camera=CAM)
    shadows = shoot(page, mode="phong-shadows", camera=CAM)
    ref_phong, fg = cpu(st, "phong")
    c = compare(phong, ref_phong, fg)
    assert c["mask_mismatch"] < 0.005 and c["mean"] < 0.2 and c["p99"] <= 1, c
    # Shadow map against shadow rays: the same shadows, up to the map's resolution at edges.
    ref_sh, _ = cpu(st, "phong-shadows")
    c = compare(shadows, ref_sh, fg)
    assert c["mean"] < 2.0 and c["frac_gt4"] < 0.05, c
    f = fg & (phong != 255).any(axis=2)
    lum = lambda im: im[f].astype(float).mean()  # noqa: E731
    # Shadows only take light away; the modes are visibly different pictures.
    assert lum(shadows) < lum(phong) - 2
    assert (shadows.astype(int) <= phong.astype(int) + 1)[f].mean() > 0.99
    assert np.abs(plt.astype(int) - phong.astype(int))[f].mean() > 5
    assert page.evaluate("window.luxel.state.mode") == "phong-shadows"


def test_frames_change_the_image(page, store_path):
    st = luxel.open(store_path)
    f0 = shoot(page, mode="plt", rep="raw", frame=0, camera=CAM)
    f1 = shoot(page, mode="plt", rep="raw", frame=1, camera=CAM)
    # Frame 1 has radii 0.8: fewer foreground pixels, a different picture, and it matches
    # the CPU's frame 1.
    assert (f1 != 255).any(axis=2).mean() < (f0 != 255).any(axis=2).mean() - 0.01
    assert (f1 != f0).any(axis=2).mean() > 0.2
    ref, fg = cpu(st, "plt", frame=1)
    c = compare(f1, ref, fg)
    assert c["mask_mismatch"] < 0.005 and c["mean"] < 0.6, c
    assert page.inner_text("#frameLabel") == "2 / 2"
    shoot(page, frame=0)


def test_colour_by_attribute_matches_cpu(page, store_path):
    st = luxel.open(store_path)
    gl = shoot(page, mode="plt", rep="raw", frame=0, colorBy="crack_distance", cmap="magma",
               camera=CAM)
    ref, fg = cpu(st, "plt", colors="crack_distance", cmap="magma")
    c = compare(gl, ref, fg)
    assert c["mask_mismatch"] < 0.005 and c["mean"] < 0.6 and c["p99"] <= 2, c
    legend = page.inner_text("#legend")
    assert "crack_distance" in legend
    shoot(page, colorBy="auto")


def test_keyboard_help_and_url_camera(page, server):
    shoot(page, mode="plt", rep="raw", frame=0, camera=CAM)
    page.keyboard.press("h")
    assert page.is_visible("#help") and "orbit" in page.inner_text("#help")
    page.keyboard.press("Escape")
    assert not page.is_visible("#help")
    page.keyboard.press("2")
    page.wait_for_function("window.luxel.state.mode === 'phong'")
    before = page.evaluate("window.luxel.state.camera.eye")
    page.keyboard.press("d")  # orbit right
    page.wait_for_function(f"window.luxel.state.camera.eye[0] !== {before[0]}")
    page.wait_for_function("location.hash.includes('mode=phong')")
    # A view is shared by its URL: a new tab with this hash shows the same camera and image.
    url = page.url
    pg2 = page.context.new_page()
    pg2.goto(url)
    pg2.evaluate("window.luxel.ready")
    assert np.allclose(pg2.evaluate("window.luxel.state.camera.eye"),
                       page.evaluate("window.luxel.state.camera.eye"), rtol=1e-5)
    assert pg2.evaluate("window.luxel.state.mode") == "phong"
    a = decode(pg2.evaluate("window.luxel.snapshot()"))
    b = decode(page.evaluate("window.luxel.snapshot()"))
    assert np.abs(a.astype(int) - b.astype(int)).max() <= 2
    pg2.close()
    page.keyboard.press("1")


def test_mouse_orbit_and_wheel_zoom(page):
    shoot(page, mode="phong", camera=CAM)
    box = page.locator("#gl").bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    d0 = np.linalg.norm(np.subtract(CAM["eye"], CAM["target"]))
    page.mouse.move(cx, cy)
    page.mouse.down()
    page.mouse.move(cx + 40, cy, steps=4)
    page.mouse.up()
    eye = page.evaluate("window.luxel.state.camera.eye")
    assert not np.allclose(eye, CAM["eye"])
    # Orbiting keeps the distance to the target.
    assert np.linalg.norm(np.subtract(eye, CAM["target"])) == pytest.approx(d0, rel=1e-5)
    page.mouse.wheel(0, 200)
    page.wait_for_function(f"Math.hypot(...window.luxel.state.camera.eye.map((x, i) => x - "
                           f"window.luxel.state.camera.target[i])) > {d0 * 1.05}")
    page.click("#reset")
    shoot(page, mode="plt")


def test_screenshot_button_saves_png(page):
    shoot(page, mode="plt", rep="raw", camera=CAM)
    with page.expect_download() as dl:
        page.click("#shot")
    path = dl.value.path()
    from PIL import Image

    im = Image.open(path)
    assert im.format == "PNG" and im.size == (W, H)
    assert dl.value.suggested_filename.endswith(".png")


def test_server_side_mode_streams_cpu_frames(browser, server, store_path):
    pg = browser.new_page()
    pg.goto(server.url + f"?render=server&size={W}x{H}&format=png")
    pg.evaluate("window.luxel.ready")
    img = shoot(pg, mode="plt", rep="vq4", frame=0, camera=CAM)
    assert pg.is_visible("#remote") and not pg.is_visible("#gl")  # what the user sees
    ref, fg = cpu(luxel.open(store_path), "plt", plts="vq4")
    assert np.abs(img.astype(int) - ref.astype(int)).max() <= 1  # the CPU image, losslessly
    # The same controls drive it: a mode switch re-renders on the server.
    img2 = shoot(pg, mode="phong")
    assert np.abs(img2.astype(int) - img.astype(int))[fg].mean() > 5
    r = pg.evaluate("window.luxel.benchmark(1.5)")
    assert r["render"] == "server" and r["frames"] >= 3, r
    assert "server: render" in pg.inner_text("#backend")
    pg.close()


def test_auto_mode_picks_server_for_software_webgl(browser, server):
    pg = browser.new_page()
    pg.goto(server.url + f"?size={W}x{H}")
    pg.evaluate("window.luxel.ready")
    info = pg.evaluate("window.luxel.info()")
    assert info["software"] is True and info["render"] == "server"
    assert "software WebGL" in pg.inner_text("#status")
    pg.keyboard.press("g")  # the toggle
    pg.wait_for_function("window.luxel.state.render === 'client'")
    pg.close()


def test_two_tabs_at_once(browser, server):
    pages = [browser.new_page() for _ in range(2)]
    for pg in pages:
        pg.goto(server.url + f"?render=client&size={W}x{H}")
    imgs = []
    for pg in pages:
        pg.evaluate("window.luxel.ready")
        imgs.append(shoot(pg, mode="plt", rep="pca8", camera=CAM))
    assert np.array_equal(imgs[0], imgs[1])
    assert (imgs[0] != 255).any(axis=2).mean() > 0.25
    for pg in pages:
        pg.close()


@pytest.mark.parametrize("n,res", [(1_000_000, 16), (1_000_000, 32), (4_000_000, 16)])
def test_atlas_layout_respects_gpu_limits(page, n, res):
    """1M particles fit this GPU's texture size and layer limits; a set that cannot fit is an
    error message, not a broken picture."""
    info = page.evaluate("window.luxel.info()")
    lay = page.evaluate(f"window.luxel.layout({n}, {res})")
    assert lay["width"] <= info["maxTexture"] and lay["height"] <= info["maxTexture"]
    assert lay["layers"] <= info["maxLayers"]
    assert lay["tx"] * lay["ty"] * lay["layers"] >= n
    assert lay["width"] == lay["tx"] * (res + 2)
    with pytest.raises(Exception, match="exceed"):
        page.evaluate(f"window.luxel.layout({info['maxLayers'] * (info['maxTexture'] // (res + 2)) ** 2 + 1}, {res})")


def test_positions_first_then_textures(browser, server):
    """With the atlas layers held back, the page still draws every particle (Phong-lit
    stand-in) from positions and radii alone; once the layers arrive it switches to PLTs."""
    pg = browser.new_page()
    held: list = []
    pg.route("**/tex/raw/layer/**", lambda route: held.append(route))
    pg.goto(server.url + f"?render=client&size={W}x{H}&mode=plt&rep=raw")
    pg.wait_for_function("document.getElementById('count').textContent.includes('particles')")
    pg.wait_for_function("window.luxel.info().layout !== null")  # textures begun, no layer yet
    early = decode(pg.evaluate("window.luxel.snapshot()"))
    assert (early != 255).any(axis=2).mean() > 0.25
    assert "layer 1 of" in pg.inner_text("#status")
    for route in held:
        route.continue_()
    pg.unroute("**/tex/raw/layer/**")
    pg.evaluate("window.luxel.ready")
    late = decode(pg.evaluate("window.luxel.snapshot()"))
    f = (late != 255).any(axis=2)
    assert np.abs(late.astype(int) - early.astype(int))[f].mean() > 5
    assert pg.inner_text("#status") == ""
    pg.close()


def test_time_series_prefetch_and_play(browser, server):
    pg = browser.new_page()
    urls: list[str] = []
    pg.on("request", lambda r: urls.append(r.url))
    pg.goto(server.url + f"?render=client&size={W}x{H}&mode=phong&frame=0")
    pg.evaluate("window.luxel.ready")
    # Frame 1's geometry is fetched ahead while frame 0 is shown.
    assert any(u.endswith("/api/frame/1/positions") for u in urls)
    pg.click("#play")
    pg.wait_for_function("window.luxel.state.frame === 1")
    pg.keyboard.press(" ")  # pause
    assert pg.evaluate("window.luxel.state.playing") is False
    pg.keyboard.press("ArrowRight")
    pg.wait_for_function("window.luxel.state.frame !== 1 || document.getElementById('frameLabel')"
                         ".textContent === '2 / 2'")
    pg.close()


def test_touch_pinch_zooms_and_drag_orbits(browser, server):
    """Two touch pointers moving apart zoom in; one pointer orbits (pointer events, as a
    touch screen sends them)."""
    pg = browser.new_page()
    pg.goto(server.url + f"?render=client&size={W}x{H}&mode=phong")
    pg.evaluate("window.luxel.ready")
    pg.evaluate(f"window.luxel.set({json.dumps({'camera': CAM})})")
    d0 = float(np.linalg.norm(np.subtract(CAM["eye"], CAM["target"])))
    pg.evaluate("""() => {
      const el = document.getElementById('view');
      const ev = (type, id, x, y) => el.dispatchEvent(new PointerEvent(type,
        {pointerId: id, pointerType: 'touch', clientX: x, clientY: y, isPrimary: id === 1, bubbles: true}));
      ev('pointerdown', 1, 90, 80); ev('pointerdown', 2, 110, 80);
      for (let k = 1; k <= 5; k++) { ev('pointermove', 1, 90 - 8 * k, 80); ev('pointermove', 2, 110 + 8 * k, 80); }
      ev('pointerup', 1, 50, 80); ev('pointerup', 2, 150, 80);
    }""")
    c = pg.evaluate("window.luxel.state.camera")
    d1 = float(np.linalg.norm(np.subtract(c["eye"], c["target"])))
    assert d1 < 0.6 * d0  # fingers 20 px -> 100 px apart
    pg.evaluate("""() => {
      const el = document.getElementById('view');
      const ev = (type, x) => el.dispatchEvent(new PointerEvent(type,
        {pointerId: 3, pointerType: 'touch', clientX: x, clientY: 80, isPrimary: true, bubbles: true}));
      ev('pointerdown', 100); ev('pointermove', 130); ev('pointerup', 130);
    }""")
    c2 = pg.evaluate("window.luxel.state.camera")
    assert not np.allclose(c2["eye"], c["eye"])
    assert float(np.linalg.norm(np.subtract(c2["eye"], c2["target"]))) == pytest.approx(d1, rel=1e-5)
    pg.close()


def test_scene_by_type_in_phong(browser):
    """A Scene (no textures) with two types: the page starts in Phong + shadows, colours by
    type with the CPU renderer's palette and legend, and offers no PLT lighting."""
    from luxel import examples

    scene = examples.cube4_inserted(4)
    cam = {"eye": [11.0, -14.0, 9.0], "target": [0.0, 0.0, 0.0], "up": [0, 0, 1], "fov": 30.0}
    with ViewServer(scene) as srv:
        pg = browser.new_page()
        pg.goto(srv.url + f"?render=client&size={W}x{H}")
        pg.evaluate("window.luxel.ready")
        assert pg.evaluate("window.luxel.state.mode") == "phong-shadows"
        assert pg.evaluate("document.querySelector('#mode option[value=plt]').disabled")
        gl = shoot(pg, mode="phong", colorBy="type", camera=cam)
        legend = pg.inner_text("#legend")
        pg.close()
    c = luxel.Camera(cam["eye"], cam["target"], cam["up"], cam["fov"], W, H)
    img, hits = luxel.render(scene, c, "phong", colors="type", return_hits=True)
    r = compare(gl, to_srgb8(img), hits >= 0)
    assert r["mask_mismatch"] < 0.005 and r["mean"] < 0.2 and r["p99"] <= 1, r
    assert "shell" in legend and "inserted" in legend


def test_shift_drag_pans(page):
    shoot(page, mode="phong", camera=CAM)
    box = page.locator("#gl").bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.keyboard.down("Shift")
    page.mouse.move(cx, cy)
    page.mouse.down()
    page.mouse.move(cx + 30, cy + 10, steps=3)
    page.mouse.up()
    page.keyboard.up("Shift")
    c = page.evaluate("window.luxel.state.camera")
    # Pan moves eye and target together: the view direction is unchanged.
    assert not np.allclose(c["target"], CAM["target"])
    np.testing.assert_allclose(np.subtract(c["eye"], c["target"]),
                               np.subtract(CAM["eye"], CAM["target"]), rtol=1e-4, atol=1e-4)
    shoot(page, mode="plt", camera=CAM)


def _analytic_T(n: np.ndarray) -> np.ndarray:
    """A texture value that is a linear, asymmetric function of the direction (no symmetry
    hides a flipped row order or azimuth): wrong conventions show at once."""
    return 0.5 + 0.3 * n[..., 0] + 0.15 * n[..., 1] - 0.04 * n[..., 2]


@pytest.mark.parametrize("parametrization", ["latlong", "equal-area"])
def test_webgl_plt_against_analytic_texture(browser, tmp_path, parametrization):
    """An oracle independent of the CPU renderer: one sphere whose texture holds T(n) at its
    texel centres (DESIGN.md: row 0 at the north pole, phi = atan2(y, x) from +x towards
    +y); every foreground pixel must show colour x T(n) for the normal a NumPy ray cast
    finds there, up to bilinear interpolation of a linear function (< 0.2 %)."""
    import luxel.store as ls
    from luxel import Frame, Scene

    res = 16
    i = (np.arange(res) + 0.5) / res
    if parametrization == "latlong":
        z = np.cos(np.pi * i)
    else:
        z = 1.0 - 2.0 * i
    phi = 2 * np.pi * (np.arange(res) + 0.5) / res
    s = np.sqrt(1 - z ** 2)
    n = np.stack([s[:, None] * np.cos(phi)[None], s[:, None] * np.sin(phi)[None],
                  np.repeat(z[:, None], res, 1)], axis=-1)
    tex = _analytic_T(n).astype(np.float32)[None]
    st = ls.create(tmp_path / "one.zarr", Scene(Frame(np.zeros((1, 3)), 2.0)))
    w = st.begin_bake(0, {"model": "analytic", "parametrization": parametrization}, n=1,
                      res=res, dtype="float16")
    w.write_chunk(0, tex)
    w.finish()
    cam = {"eye": [6.0, -8.0, 5.0], "target": [0.0, 0.0, 0.0], "up": [0, 0, 1], "fov": 30.0}
    with ViewServer(tmp_path / "one.zarr") as srv:
        pg = browser.new_page()
        pg.goto(srv.url + f"?render=client&size={W}x{H}")
        pg.evaluate("window.luxel.ready")
        gl = shoot(pg, mode="plt", rep="raw", camera=cam).astype(float)
        pg.close()
    c = luxel.Camera(cam["eye"], cam["target"], cam["up"], cam["fov"], W, H)
    o, d = c.rays()
    b = (o * d).sum(-1)
    disc = b ** 2 - ((o ** 2).sum(-1) - 4.0)
    t = -b - np.sqrt(np.maximum(disc, 0))
    normal = (o + t[..., None] * d) / 2.0
    # Away from the silhouette (a pixel may go either way) and from the polar caps above
    # the first and below the last row of texel centres, where the lookup clamps (equal-area
    # rows are wide there: the cap reaches theta = 20 degrees at 16 rows).
    zc = np.abs(z[0])
    fg = (disc > 0.05) & (np.abs(normal[..., 2]) < zc)
    from luxel.rendering.colors import DEFAULT_SRGB, linear_to_srgb, srgb_to_linear

    want = linear_to_srgb(srgb_to_linear(DEFAULT_SRGB)[None, None] *
                          _analytic_T(normal)[..., None]) * 255
    err = np.abs(gl - want).max(axis=2)[fg]
    assert fg.mean() > 0.1
    assert err.mean() < 1.0 and np.percentile(err, 99) < 3, (err.mean(), np.percentile(err, 99))


def test_notebook_widget_front_end_embeds_viewer(browser, store_path):
    """luxel.show's anywidget front end, run in the browser with a stand-in model: it makes
    an iframe onto the viewer's URL, which loads and draws."""
    pytest.importorskip("anywidget")
    from luxel.view.widget import show, shutdown

    w = show(store_path, height=300, mode="phong", render="client", size=f"{W}x{H}")
    try:
        pg = browser.new_page()
        pg.goto(w.url.split("?")[0] + "web/shaders/common.glsl")  # any page of the same origin
        pg.evaluate("""async ([esm, url, height]) => {
          const mod = await import(URL.createObjectURL(new Blob([esm], {type: 'text/javascript'})));
          const model = { get: (k) => ({url, height})[k], on: () => {} };
          document.body.textContent = '';
          mod.default.render({ model, el: document.body });
        }""", [w._esm, w.url, w.height])
        frame = pg.frame_locator("iframe")
        assert pg.locator("iframe").get_attribute("src") == w.url
        assert pg.evaluate("document.querySelector('iframe').style.height") == "300px"
        frame.locator("#count").wait_for()
        pg.wait_for_function("document.querySelector('iframe').contentWindow.luxel !== undefined")
        pg.evaluate("document.querySelector('iframe').contentWindow.luxel.ready")
        assert pg.evaluate("document.querySelector('iframe').contentWindow.luxel.state.mode") == "phong"
        pg.close()
    finally:
        shutdown()
