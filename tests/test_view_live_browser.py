"""``luxel view FILE`` in Chromium: Phong + shadows at once, textures arriving while the
test watches, the final picture equal to the CPU render of the finished store (client and
server modes). Skipped like tests/test_view_browser.py without Chromium or Playwright."""

from __future__ import annotations

import time

import numpy as np
import pytest

from .test_view_browser import CHROMIUM, FLAGS, H, W, compare, decode, shoot, sync_api  # noqa: F401
from .test_view_live import write_block

import luxel
from luxel.rendering import to_srgb8
from luxel.view import ViewServer
from luxel.view.live import store_for

pytestmark = pytest.mark.timeout(600)
CAM = {"eye": [-60.0, 80.0, 55.0], "target": [15.0, 15.0, 8.0], "up": [0.0, 0.0, 1.0], "fov": 30.0}


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    with sync_api.sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(
            str(tmp_path_factory.mktemp("chromium-live")), executable_path=CHROMIUM,
            headless=True, args=FLAGS)
        yield ctx
        ctx.close()


def cpu_plt(store_path):
    cam = luxel.Camera(CAM["eye"], CAM["target"], CAM["up"], CAM["fov"], W, H)
    img, hits = luxel.render(luxel.open(store_path), cam, "plt", plts="raw", return_hits=True)
    return to_srgb8(img), hits >= 0


@pytest.mark.parametrize("render,model", [("client", "ao"), ("server", "ao"), ("client", "di")])
def test_plain_file_turns_from_phong_into_gi_while_watched(browser, tmp_path, render, model):
    file = write_block(tmp_path / "block.npz")
    st = store_for(file)
    # DI: a gathering bake, so a 2-sample preview first (luxel/view/preview.py), each of its
    # chunks replaced by the real bake's (few samples: a quick test).
    opts = ("--samples", "4", "--prepass-samples", "2") if model == "di" else ()
    srv = ViewServer(st, bake=model, bake_options=opts).start()
    pg = browser.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    try:
        pg.goto(srv.url + f"?render={render}&size={W}x{H}&format=png")
        pg.evaluate("window.luxel.ready")
        first = shoot(pg, camera=CAM)
        s = pg.evaluate("window.luxel.status()")
        assert s["bake"] is not None and not s["bake"]["frames"][0]["complete"]
        assert s["bake"]["frames"][0]["chunks_done"] < 2
        # Phong + shadows first (the lighting menu says plt once the bake has begun).
        sh = shoot(pg, mode="phong-shadows")
        assert np.abs(first.astype(int) - sh.astype(int)).mean() < 1.0
        pg.evaluate("window.luxel.set({mode: 'plt'})")
        seen, images, previews = set(), [], set()
        t0 = time.time()
        while time.time() - t0 < 300:
            # The page's last status and its readout (written from the same poll).
            f, text = pg.evaluate("[window.luxel.status().bake.frames[0],"
                                  " document.getElementById('bake').textContent]")
            seen.add(f["chunks_done"])
            if f.get("preview_chunks_done") and f["chunks_done"] < (f["n_chunks"] or 0):
                previews.add(f["preview_chunks_done"])
                assert "preview at 2 samples per texel" in text, text
            if render == "server":
                images.append(shoot(pg))
            if f["complete"]:
                break
            time.sleep(0.5)
        assert len(seen - {0, None}) >= 2, seen  # textures arrived in several steps
        assert bool(previews) == (model == "di"), previews
        assert "baked" in pg.inner_text("#bake")
        time.sleep(2.5)  # the page notices the finished bake and loads the final set
        final = shoot(pg, mode="plt", rep="raw")
        ref, fg = cpu_plt(st.path)
        c = compare(final, ref, fg)
        if render == "client":
            # The page that watched the bake ends where a page opened on the finished store
            # starts, to the bit ...
            fresh = browser.new_page()
            fresh.goto(srv.url + f"?render=client&size={W}x{H}")
            fresh.evaluate("window.luxel.ready")
            again = shoot(fresh, camera=CAM, mode="plt", rep="raw")
            fresh.close()
            assert np.array_equal(final, again)
            # ... and matches the CPU renderer within the viewer's tolerance (docs/view.md;
            # the mean is looser than the small test store's 0.6: one particle of this view
            # differs in WebGL on a finished store too, a known impostor/CPU difference).
            assert c["mask_mismatch"] < 0.005 and c["mean"] < 1.0 and c["p99"] <= 2, c
            assert c["frac_gt4"] < 0.005, c
        else:
            assert np.abs(final.astype(int) - ref.astype(int)).max() <= 1
        assert np.abs(final.astype(int) - sh.astype(int))[fg].mean() > 5  # GI, not Phong
        assert errors == []
    finally:
        pg.close()
        srv.stop()
