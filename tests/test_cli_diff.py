"""`luxel diff A B`: one line or JSON, the error image and its scale, errors."""

import json
import math

import numpy as np
import pytest
from PIL import Image

from luxel.cli import main
from luxel.rendering import write_png
from luxel.rendering.comparison import diff


def _run(args):
    try:
        return main([str(a) for a in args])
    except SystemExit as e:
        return e.code


@pytest.fixture
def pair(tmp_path):
    a = np.ones((24, 32, 3), np.float32)
    a[4:20, 6:26] = 0.4
    b = a.copy()
    b[4:20, 6:26] += 0.02
    b[10, 10] = 0.9
    np.save(tmp_path / "a.npy", a)
    np.save(tmp_path / "b.npy", b)
    return tmp_path / "a.npy", tmp_path / "b.npy", a, b


def test_identical(pair, capsys):
    pa, _, _, _ = pair
    assert _run(["diff", pa, pa]) == 0
    out = capsys.readouterr().out.strip()
    assert out.startswith("rmse 0  psnr inf dB  ssim 1.0000  max 0  foreground 320 of 768")
    assert _run(["diff", pa, pa, "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["rmse"] == 0 and r["psnr"] is None and r["ssim"] == pytest.approx(1.0)


def test_json_and_error_image(pair, tmp_path, capsys):
    pa, pb, a, b = pair
    err = tmp_path / "err.png"
    assert _run(["diff", pa, pb, "-o", err, "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    want = diff(a, b)
    assert r["rmse"] == pytest.approx(want.rmse) and r["psnr"] == pytest.approx(want.psnr)
    assert r["ssim"] == pytest.approx(want.ssim) and r["n_foreground"] == 320
    assert r["scale"] == [0.0, pytest.approx(0.5)] and r["cmap"] == "magma"
    im = np.asarray(Image.open(err))
    assert im.shape == (24, 32, 3)
    assert tuple(im[0, 0]) == (188, 188, 188)  # grey background (linear 0.5)
    assert _run(["diff", pa, pb, "-o", err, "--scale", "0.1", "--cmap", "viridis"]) == 0
    line = capsys.readouterr().out.strip()
    assert line.endswith(f"; {err}: viridis from 0 to 0.1 (per-pixel RMS error over RGB, linear)")
    assert len(line.splitlines()) == 1


def test_png_inputs_and_masks(pair, tmp_path, capsys):
    pa, pb, a, b = pair
    write_png(tmp_path / "a.png", a)
    assert _run(["diff", tmp_path / "a.png", pa, "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert 0 < r["rmse"] < 0.5 / 255 * 1.1  # 8-bit quantisation, linear
    hits = np.full((24, 32), -1, np.int32)
    hits[10, 10] = 7
    np.save(tmp_path / "hits.npy", hits)
    assert _run(["diff", pa, pb, "--mask", tmp_path / "hits.npy", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["n_foreground"] == 1 and r["rmse"] == pytest.approx(0.5, rel=1e-6)
    assert r["psnr"] == pytest.approx(20 * math.log10(2), rel=1e-6)


def test_errors(pair, tmp_path, capsys):
    pa, pb, a, _ = pair
    np.save(tmp_path / "small.npy", a[:20])
    assert _run(["diff", pa, tmp_path / "small.npy", "-o", tmp_path / "e.png"]) == 1
    err = capsys.readouterr().err.strip()
    assert err == f"luxel: error: {pa} vs {tmp_path / 'small.npy'}: the images differ in shape: (24, 32) and (20, 32)"
    assert not (tmp_path / "e.png").exists()
    assert _run(["diff", pa, tmp_path / "missing.npy"]) == 1
    assert "missing.npy" in capsys.readouterr().err
    (tmp_path / "junk.npy").write_bytes(b"not an array")
    assert _run(["diff", pa, tmp_path / "junk.npy"]) == 1
    assert "junk.npy: not a .npy image" in capsys.readouterr().err
    assert _run(["diff", pa, pb, "--mask-from", "C"]) == 2
