"""luxel.view server: the arrays it serves, caching and ranges, rejection of bad requests,
padded atlas tiles (exact bilinear), the server-side renderer, the CLI and the widget.

Everything goes through a real uvicorn server on 127.0.0.1 and real HTTP (http.client,
which sends paths exactly as written, so traversal attempts reach the server unnormalised).
"""

from __future__ import annotations

import http.client
import json
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import luxel
from luxel import Frame, Scene, examples

pytest.importorskip("starlette")
pytest.importorskip("uvicorn")

from luxel.view import ViewServer  # noqa: E402
from luxel.view.data import BLACK_TILE, pad_tiles, pad_tiles_to_layer  # noqa: E402


def build_store(base: Path, parametrization: str = "latlong") -> Path:
    """A small 2-frame store (frame 1: the same block with radii 0.8), AO textures, with
    cull/pca8/pca5-f16/vq4 (lat-long, uint8), or a 1-frame raw-only store (equal-area,
    float16). Built once per
    pytest session (other view test modules reuse it through the same path)."""
    from luxel.baking import AmbientOcclusion, bake_to_store
    from luxel.compress import compress_store
    import luxel.store as ls

    path = base / f"view-{parametrization}.zarr"
    if (path / ".complete").exists():
        return path
    f0 = examples.cracked_block(10, 10, 6)[0]
    frames = [f0]
    if parametrization == "latlong":
        frames.append(Frame(f0.positions, f0.radii * 0.8, types=f0.types,
                            type_names=f0.type_names, attributes=f0.attributes))
    st = ls.create(path, Scene(frames), overwrite=True)
    # The equal-area store also has float16 texels (R16F atlas), the other a uint8 bake.
    bake_to_store(st, AmbientOcclusion(), 16, 8, 0, progress=False, chunk_size=256,
                  parametrization=parametrization,
                  dtype="uint8" if parametrization == "latlong" else "float16")
    if parametrization == "latlong":
        compress_store(st, pca=8, vq=4, progress=False)
        # K = 5 with float16 coefficients: rows padded to 8, the shader's other branch.
        compress_store(st, pca=5, pca_coefficients="float16", cull=False, progress=False)
    (path / ".complete").touch()
    return path


@pytest.fixture(scope="session")
def store_path(tmp_path_factory) -> Path:
    return build_store(tmp_path_factory.getbasetemp())


@pytest.fixture(scope="module")
def server(store_path):
    with ViewServer(store_path) as srv:
        yield srv


def get(srv, path: str, headers: dict | None = None, method: str = "GET"):
    c = http.client.HTTPConnection("127.0.0.1", srv.port, timeout=30)
    c.request(method, path, headers=headers or {})
    r = c.getresponse()
    body = r.read()
    c.close()
    return r.status, dict((k.lower(), v) for k, v in r.getheaders()), body


def test_binds_loopback_and_serves_page(server):
    assert server.host == "127.0.0.1"
    status, h, body = get(server, "/")
    assert status == 200 and h["content-type"].startswith("text/html")
    assert b'src="web/viewer.js"' in body
    for f in ("web/viewer.js", "web/gl.js", "web/camera.js", "web/remote.js",
              "web/shaders/sphere.vert", "web/shaders/sphere.frag", "web/shaders/common.glsl"):
        status, h, body = get(server, "/" + f)
        assert status == 200, f
        if f.endswith(".js"):
            assert h["content-type"].startswith("text/javascript")  # module scripts need it


def test_info_describes_store(server, store_path):
    status, _, body = get(server, "/api/info")
    d = json.loads(body)
    st = luxel.open(store_path)
    assert status == 200
    assert d["n_frames"] == 2 and [f["n"] for f in d["frames"]] == [st.frame_n(0)] * 2
    assert d["frames"][0]["reps"] == ["raw", "cull", "pca5-f16", "pca8", "vq4"]
    assert d["frames"][0]["res"] == 16 and d["frames"][0]["parametrization"] == "latlong"
    assert "crack_distance" in d["attributes"]


def test_arrays_are_the_store_arrays(server, store_path):
    st = luxel.open(store_path)
    f1 = st.scene[1]
    _, _, pos = get(server, "/api/frame/1/positions")
    _, _, rad = get(server, "/api/frame/1/radii")
    np.testing.assert_array_equal(np.frombuffer(pos, "<f4").reshape(-1, 3), f1.positions)
    np.testing.assert_array_equal(np.frombuffer(rad, "<f4"), f1.radii)
    _, h, val = get(server, "/api/frame/0/values/crack_distance")
    v = np.frombuffer(val, "<f4")
    np.testing.assert_array_equal(v, st.scene[0].attributes["crack_distance"].astype(np.float32))
    lo, hi = map(float, h["x-luxel-range"].split(","))
    assert lo == pytest.approx(float(v.min())) and hi == pytest.approx(float(v.max()))


@pytest.mark.parametrize("rep", ["raw", "cull", "vq4", "pca8", "pca5-f16"])
def test_textures_decode_to_the_representation(server, store_path, rep):
    """Atlas layers + tile indices (+ coefficients) reproduce what the store decodes."""
    from luxel.compress.store import load_rep

    st = luxel.open(store_path)
    want = st.plts(0).textures if rep == "raw" else load_rep(st, 0, rep).decode()
    _, _, meta = get(server, f"/api/frame/0/tex/{rep}/meta")
    meta = json.loads(meta)
    p, tx, ty = meta["res"] + 2, 7, 5
    tiles = []
    dt = np.uint8 if meta["format"] == "u8" else "<f2"
    for layer in range(-(-meta["tiles"] // (tx * ty))):
        status, h, body = get(server, f"/api/frame/0/tex/{rep}/layer/{layer}?tx={tx}&ty={ty}")
        assert status == 200
        rows, cols = map(int, h["x-luxel-shape"].split(","))
        img = np.frombuffer(body, dt).reshape(rows, cols).astype(np.float64)
        t = img.reshape(rows // p, p, tx, p).transpose(0, 2, 1, 3).reshape(-1, p, p)
        tiles.append(t)
    tiles = np.concatenate(tiles)[:meta["tiles"]]
    np.testing.assert_array_equal(tiles, pad_tiles(tiles[:, 1:-1, 1:-1]))  # padding intact
    tiles = tiles[:, 1:-1, 1:-1] * (meta["scale"])
    _, _, tb = get(server, f"/api/frame/0/tex/{rep}/tile")
    tile = np.frombuffer(tb, "<u4")
    if meta["kind"] == "pca":
        _, _, cb = get(server, f"/api/frame/0/tex/{rep}/coef")
        if meta["coef_format"] == "u8":
            q = np.frombuffer(cb, np.uint8).reshape(len(tile), meta["stride"])[:, :meta["k"]]
            lo, hi = np.array(meta["lo"]), np.array(meta["hi"])
            c = lo + q / 255.0 * (hi - lo)
        else:
            c = np.frombuffer(cb, "<f2").reshape(len(tile), meta["stride"]).astype(np.float64)
            assert meta["stride"] == 8 and not c[:, meta["k"]:].any()
            c = c[:, :meta["k"]]
        got = tiles[0] + np.einsum("nk,kij->nij", c, tiles[1:])
        got[tile == BLACK_TILE] = 0
        # float16 mean and basis: < 2e-3 in T.
        np.testing.assert_allclose(got, want, atol=2e-3)
    else:
        got = np.where((tile == BLACK_TILE)[:, None, None], 0.0,
                       tiles[np.minimum(tile, len(tiles) - 1)])
        np.testing.assert_allclose(got, want, atol=1e-6)


def _bilinear_wrap_clamp(t, row, col):
    """The CPU renderer's lookup: texel centres at +0.5, wrap in columns, clamp in rows."""
    h, w = t.shape
    y = np.clip(row - 0.5, 0, h - 1)
    x = col - 0.5
    i0 = np.floor(y).astype(int)
    i1 = np.minimum(i0 + 1, h - 1)
    fy = y - i0
    j0 = np.floor(x).astype(int)
    fx = x - j0
    j1 = (j0 + 1) % w
    j0 %= w
    return ((1 - fy) * ((1 - fx) * t[i0, j0] + fx * t[i0, j1])
            + fy * ((1 - fx) * t[i1, j0] + fx * t[i1, j1]))


def _bilinear_hw(img, x, y):
    """Hardware-style bilinear of an image at texel coordinates (x, y), centres at +0.5."""
    x0 = np.floor(x - 0.5).astype(int)
    y0 = np.floor(y - 0.5).astype(int)
    fx, fy = x - 0.5 - x0, y - 0.5 - y0
    return ((1 - fy) * ((1 - fx) * img[y0, x0] + fx * img[y0, x0 + 1])
            + fy * ((1 - fx) * img[y0 + 1, x0] + fx * img[y0 + 1, x0 + 1]))


def test_padded_tiles_make_hardware_bilinear_exact():
    """Sampling a padded tile in an atlas at (1 + col, 1 + row), with no clamping or
    wrapping logic at all, equals the wrap-in-phi / clamp-in-theta lookup everywhere,
    including the seam at phi = 0 and both poles; neighbours never bleed in."""
    rng = np.random.default_rng(3)
    tiles = rng.random((6, 8, 8))
    layer = pad_tiles_to_layer(tiles, tiles_x=4)
    assert layer.shape == (2 * 10, 4 * 10)
    row = rng.uniform(0, 8, 4000)
    col = rng.uniform(0, 8, 4000)
    row[:4], col[:4] = [0, 8, 0, 8], [0, 0, 8, 8]  # corners: poles and the seam
    for k in range(6):
        oy, ox = (k // 4) * 10, (k % 4) * 10
        got = _bilinear_hw(layer, ox + 1 + col, oy + 1 + row)
        np.testing.assert_allclose(got, _bilinear_wrap_clamp(tiles[k], row, col), atol=1e-12)


def test_http_caching_and_ranges(server, store_path):
    status, h, body = get(server, "/api/frame/0/positions")
    assert status == 200 and h["cache-control"] == "no-cache" and h["accept-ranges"] == "bytes"
    etag = h["etag"]
    status, h2, b2 = get(server, "/api/frame/0/positions", {"If-None-Match": etag})
    assert status == 304 and b2 == b""
    status, h3, b3 = get(server, "/api/frame/0/positions", {"Range": "bytes=12-23"})
    assert status == 206 and b3 == body[12:24]
    assert h3["content-range"] == f"bytes 12-23/{len(body)}"
    status, _, b4 = get(server, "/api/frame/0/positions", {"Range": "bytes=-12"})
    assert status == 206 and b4 == body[-12:]
    status, h5, _ = get(server, "/api/frame/0/positions", {"Range": f"bytes={len(body)}-"})
    assert status == 416 and h5["content-range"] == f"bytes */{len(body)}"
    # Frames differ in radii, so their ETags differ; the same array's ETag is stable.
    assert get(server, "/api/frame/1/radii")[1]["etag"] != get(server, "/api/frame/0/radii")[1]["etag"]
    assert get(server, "/api/frame/0/positions")[1]["etag"] == etag


@pytest.mark.parametrize("path", [
    "/web/../server.py", "/web/../../view/server.py", "/web/%2e%2e/server.py",
    "/web/..%2fserver.py", "/web/%2e%2e%2f%2e%2e%2f__init__.py", "/web/shaders/../../data.py",
    "/web//etc/passwd", "/web/%2Fetc%2Fpasswd", "/../../etc/passwd", "/etc/passwd",
    "/web/.hidden", "/web/shaders/", "/api/frame/0/tex/..%2f..%2fplts/meta",
])
def test_rejects_path_traversal(server, path):
    status, _, body = get(server, path)
    assert 400 <= status < 500
    assert b"import" not in body and b"root:" not in body


@pytest.mark.parametrize("path,code", [
    ("/api/frame/x/positions", 400), ("/api/frame/-1/positions", 400),
    ("/api/frame/99/positions", 404), ("/api/frame/0/nothing", 404),
    ("/api/frame/0/values/no_such_attribute", 404), ("/api/frame/0/values/a%20b", 404), ("/api/frame/0/values/", 400),
    ("/api/frame/0/tex/nope/meta", 404), ("/api/frame/0/tex/raw/nothing", 404),
    ("/api/frame/0/tex/raw/coef", 404), ("/api/frame/0/tex/raw/layer/0", 400),
    ("/api/frame/0/tex/raw/layer/0?tx=0&ty=1", 400), ("/api/frame/0/tex/raw/layer/0?tx=a&ty=1", 400),
    ("/api/frame/0/tex/raw/layer/0?tx=5000&ty=1", 400), ("/api/frame/0/tex/raw/layer/x?tx=1&ty=1", 400),
    ("/api/frame/0/tex/raw/layer/999?tx=8&ty=8", 404), ("/api/colormap/no_such_map", 404),
    ("/api/frame/0/tex/raw/layer/0?tx=8&ty=8", 200),
])
def test_rejects_malformed_requests(server, path, code):
    status, h, body = get(server, path)
    assert status == code, body
    if code >= 400 and h.get("content-type", "").startswith("application/json"):
        assert json.loads(body)["error"]


def test_rejects_other_methods_and_hosts(server):
    assert get(server, "/api/info", method="POST")[0] == 405
    assert get(server, "/api/frame/0/positions", method="DELETE")[0] == 405
    # DNS rebinding: a foreign Host name is refused on a loopback server.
    assert get(server, "/api/info", {"Host": "evil.example:80"})[0] == 400
    assert get(server, "/api/info", {"Host": f"localhost:{server.port}"})[0] == 200


def _ws_roundtrip(port: int, messages: list[str], origin: str | None = None) -> list:
    from websockets.sync.client import connect

    out = []
    headers = {"Origin": origin} if origin else None
    with connect(f"ws://127.0.0.1:{port}/ws/render", additional_headers=headers,
                 open_timeout=30) as ws:
        for m in messages:
            ws.send(m)
            data = ws.recv(timeout=120)
            n = struct.unpack("<I", data[:4])[0]
            out.append((json.loads(data[4:4 + n]), data[4 + n:]))
    return out


def test_server_side_rendering_matches_cpu_renderer(server, store_path):
    from PIL import Image
    import io

    cam = luxel.Camera((40, -52, 36), (0, 0, -1), (0, 0, 1), 30, 96, 64)
    req = {"eye": cam.eye, "target": cam.target, "width": 96, "height": 64, "mode": "plt",
           "rep": "vq4", "format": "png", "color_by": "crack_distance", "cmap": "magma", "id": 5}
    bad = [json.dumps({**req, "mode": "nope"}), "not json", b"\x00binary", "[1, 2]",
           json.dumps({**req, "width": 9}), json.dumps({**req, "fov": "wide"}),
           json.dumps({**req, "eye": [0, 0]}), json.dumps({**req, "frame": 7})]
    replies = _ws_roundtrip(server.port, [json.dumps(req)] + bad)
    header, data = replies[0]
    assert header["id"] == 5 and "error" not in header and header["render_ms"] > 0
    got = np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))
    st = luxel.open(store_path)
    from luxel.rendering import to_srgb8

    want = to_srgb8(luxel.render(st, cam, "plt", plts="vq4", colors="crack_distance",
                                              cmap="magma"))
    # The streamed PNG is the CPU image, up to the fast sRGB table's one level.
    assert np.abs(got.astype(int) - want.astype(int)).max() <= 1
    for header, data in replies[1:]:
        assert header["error"] and data == b""


def test_websocket_rejects_foreign_origin(server):
    from websockets.exceptions import InvalidStatus, ConnectionClosed

    with pytest.raises((InvalidStatus, ConnectionClosed)):
        _ws_roundtrip(server.port, ['{"eye": [1, 1, 1], "target": [0, 0, 0]}'],
                      origin="http://evil.example")


def test_fast_srgb_matches_to_srgb8():
    from luxel.rendering import to_srgb8
    from luxel.view._encode import srgb8

    x = np.random.default_rng(0).random((64, 64, 3)).astype(np.float32) ** 3 * 1.2
    x[0, 0] = [np.nan, -1, 0]
    x[0, 1] = [1e-5, 1.0, 5.0]
    d = np.abs(srgb8(x).astype(int) - to_srgb8(x).astype(int))
    assert d.max() <= 1 and (d > 0).mean() < 0.01


def test_scene_without_textures_serves_phong_only():
    with ViewServer(examples.cube4()) as srv:
        d = json.loads(get(srv, "/api/info")[2])
        assert d["frames"][0]["reps"] == [] and d["frames"][0]["n"] == 64
        assert get(srv, "/api/frame/0/tex/raw/meta")[0] == 404


def test_cli_view_serves_until_stopped(store_path):
    """`luxel view STORE --no-browser --port N` as a real process: answers, then stops on SIGINT."""
    import socket

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    p = subprocess.Popen([sys.executable, "-m", "luxel.cli", "view", str(store_path),
                          "--no-browser", "--port", str(port), "--threads", "1"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = p.stdout.readline()
        assert f"http://127.0.0.1:{port}/" in line
        for _ in range(100):
            try:
                c = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
                c.request("GET", "/api/info")
                r = c.getresponse()
                assert r.status == 200 and json.loads(r.read())["n_frames"] == 2
                break
            except ConnectionRefusedError:
                time.sleep(0.1)
        else:
            pytest.fail("luxel view did not answer")
    finally:
        p.send_signal(2)
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            pytest.fail("luxel view did not stop on SIGINT")
    assert p.returncode in (0, 130, -2)


def test_show_widget_embeds_the_viewer(store_path):
    pytest.importorskip("anywidget")
    from luxel.view.widget import show, shutdown

    w = show(store_path, height=400, mode="phong")
    try:
        assert w.url.startswith("http://127.0.0.1:") and "mode=phong" in w.url
        assert w.height == 400
        assert "iframe" in w._esm
        port = int(w.url.split(":")[2].split("/")[0])
        c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
        c.request("GET", "/api/info")
        assert c.getresponse().status == 200
        # The same data object reuses its server.
        assert show(store_path).url.split("?")[0] == w.url.split("?")[0]
    finally:
        shutdown()
