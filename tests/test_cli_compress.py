"""`luxel compress STORE ...` and the representations in `luxel info STORE`, in-process."""

import shutil

import numpy as np
import pytest

import luxel.store as ls
from luxel.baking import AmbientOcclusion, bake_to_store
from luxel.cli import main
from luxel.compress import load_rep, pca
from luxel.scene import examples


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    p = tmp_path_factory.mktemp("baked") / "cb.zarr"
    st = ls.create(p, examples.cracked_block(8, 8, 6))
    bake_to_store(st, AmbientOcclusion(), 16, 8, 0, progress=False, chunk_size=128)
    return p


@pytest.fixture
def store(baked, tmp_path):
    p = tmp_path / "cb.zarr"
    shutil.copytree(baked, p)
    return p


def _run(args):
    try:
        return main([str(a) for a in args])
    except SystemExit as e:
        return e.code


def test_compress_prints_table_and_info_lists_reps(store, capsys):
    assert _run(["compress", store, "--pca", "8", "--vq", "4", "--threads", "1"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split() == ["frame", "rep", "B/particle", "ratio", "PSNR", "dB", "max", "err",
                              "encode", "s"]
    rows = {line.split()[1]: line.split() for line in out[1:4]}
    assert set(rows) == {"cull", "pca8", "vq4"}
    assert rows["cull"][4] == "inf" and rows["cull"][5] == "0.000"
    m = ls.open(store).read_rep(0, "pca8")[2]
    assert rows["pca8"][2] == f"{m['bytes_per_particle']:.2f}"
    assert rows["pca8"][4] == f"{m['psnr']:.2f}"
    assert out[4].startswith(f"compressed {store}: 1 frame(s)")
    t = ls.open(store).plts(0).textures
    assert np.array_equal(load_rep(store, 0, "pca8").decode(), pca(t, 8, "uint8").decode())

    assert _run(["info", store]) == 0
    info = capsys.readouterr().out
    assert "reps cull, pca8, vq4" in info
    line = next(x for x in info.splitlines() if x.strip().startswith("pca8 "))
    assert f"{m['bytes_per_particle']:.2f} B/particle" in line and "PSNR" in line
    assert "stale" not in info


def test_options_frames_quiet_and_stale(store, capsys):
    assert _run(["compress", store, "--pca", "4", "--pca-coefficients", "float16", "--no-cull",
                 "--frames", "0:1", "--vq", "2", "--vq-method", "exact", "-q"]) == 0
    assert capsys.readouterr().out == ""
    st = ls.open(store)
    assert st.reps(0) == ["pca4-f16", "vq2"]
    assert st.read_rep(0, "vq2")[1]["method"] == "exact"
    # re-bake with other parameters: info flags the reps as stale
    bake_to_store(ls.open(store, "r+"), AmbientOcclusion(), 16, 4, 0, progress=False,
                  chunk_size=128, force=True)
    assert _run(["info", store]) == 0
    assert capsys.readouterr().out.count("stale: the PLTs were re-baked") == 2


@pytest.mark.parametrize("args, code, msg", [
    (["--pca", "300"], 1, "frame 0: pca K=300 is larger than res*res=256"),
    (["--vq", "0.5"], 1, "vq ratio must be >= 1"),
    (["--no-cull"], 2, "nothing to do"),
    (["--pca", "4", "--frames", "3"], 2, "out of range"),
    (["--pca", "4", "--frames", "1:"], 2, "selects no frame"),
    (["--pca", "x"], 2, "invalid int value"),
    (["--vq", "4", "--vq-method", "kmeans"], 2, "invalid choice"),
])
def test_errors(store, capsys, args, code, msg):
    assert _run(["compress", store, "-q"] + args) == code
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.strip()]
    assert msg in lines[-1] and "Traceback" not in err
    if code == 1:
        assert len(lines) == 1 and lines[0].startswith("luxel: error: ")
    assert ls.open(store).reps(0) == []


def test_errors_store(tmp_path, capsys):
    assert _run(["compress", tmp_path / "missing.zarr", "--pca", "4"]) == 1
    assert "no such store" in capsys.readouterr().err
    p = tmp_path / "unbaked.zarr"
    ls.create(p, examples.gas(20))
    assert _run(["compress", p, "--pca", "4"]) == 1
    err = capsys.readouterr().err
    assert err.strip() == f"luxel: error: {p}: no frame has PLTs; run `luxel bake` first"


def test_a_rebake_within_the_same_second_still_marks_reps_stale(store, capsys, monkeypatch):
    # Bake timestamps have one-second resolution; the bake_id tells two bakes apart.
    import luxel.store._bake as sb

    monkeypatch.setattr(sb, "now", lambda: "2026-12-15T12:00:00+00:00")
    bake_to_store(ls.open(store, "r+"), AmbientOcclusion(), 16, 3, 0, progress=False,
                  chunk_size=128, force=True)
    assert _run(["compress", store, "--pca", "4", "--no-cull", "-q"]) == 0
    assert _run(["info", store]) == 0
    assert "stale" not in capsys.readouterr().out
    bake_to_store(ls.open(store, "r+"), AmbientOcclusion(), 16, 4, 0, progress=False,
                  chunk_size=128, force=True)
    assert _run(["info", store]) == 0
    assert capsys.readouterr().out.count("stale: the PLTs were re-baked") == 1
