"""The store: scene round trip, plain-zarr readability, open errors, representations, info."""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import zarr

import luxel.store as ls
from luxel.errors import LuxelError
from luxel.scene import Frame, Scene, examples
from luxel.store import StoreError


def _frames_equal(a: Frame, b: Frame) -> None:
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.radii, b.radii)
    assert np.array_equal(a.types, b.types)
    assert a.type_names == b.type_names
    assert list(a.attributes) == list(b.attributes)
    for k in a.attributes:
        x, y = np.asarray(a.attributes[k]), np.asarray(b.attributes[k])
        assert x.dtype == y.dtype and np.array_equal(x, y), k
    if a.box is None:
        assert b.box is None
    else:
        assert np.array_equal(a.box, b.box)


def _mixed_scene() -> Scene:
    rng = np.random.default_rng(1)
    frames = []
    for n in (5, 17, 1):
        frames.append(Frame(
            rng.normal(size=(n, 3)), rng.uniform(0.5, 2.0, n),
            types=rng.integers(0, 3, n), type_names=("a", "b", "c"),
            attributes={"charge": rng.normal(size=n).astype(np.float32),
                        "velocity": rng.normal(size=(n, 3)),
                        "id": np.arange(n, dtype=np.int64),
                        "bad/name": np.ones(n, bool),
                        "element": np.array(["H", "He", "O"] * n)[:n]},
            box=[[-5, -5, -5], [5, 5, 5]] if n != 17 else None,
        ))
    return Scene(frames, source="mixed", metadata={"timesteps": [0, 10, 20]})


@pytest.mark.parametrize("make", [lambda: examples.gas(300, seed=3),
                                  lambda: examples.cracked_block(6, 5, 4),
                                  _mixed_scene])
def test_round_trip(tmp_path: Path, make) -> None:
    scene = make()
    st = ls.create(tmp_path / "s.zarr", scene)
    assert st.n_frames == len(scene)
    again = ls.open(tmp_path / "s.zarr")
    back = again.scene
    assert back.is_lazy and len(back) == len(scene)
    for k in range(len(scene)):
        assert again.frame_n(k) == len(scene[k])
        _frames_equal(scene[k], back[k])
        assert back[k].where == f"{tmp_path / 's.zarr'}, frame {k}"


def test_lazy_scene_in_and_out(tmp_path: Path) -> None:
    src = _mixed_scene()
    loaded = []

    def loader(k: int) -> Frame:
        loaded.append(k)
        return src[k]

    lazy = Scene.lazy(3, loader, source="lazy")
    st = ls.create(tmp_path / "s.zarr", lazy, frames=[2, 0])
    assert st.n_frames == 2
    _frames_equal(st.scene[0], src[2])
    _frames_equal(st.scene[1], src[0])
    assert sorted(set(loaded)) == [0, 2]
    assert zarr.open_group(tmp_path / "s.zarr/frames/00000", mode="r").attrs["source_frame"] == 2


def test_readable_with_plain_zarr(tmp_path: Path) -> None:
    scene = examples.gas(200, seed=2)
    ls.create(tmp_path / "s.zarr", scene)
    g = zarr.open_group(tmp_path / "s.zarr", mode="r", zarr_format=3)
    assert g.attrs["luxel_store_version"] == ls.STORE_VERSION
    assert g.attrs["n_frames"] == 1
    f = g["frames/00000"]
    assert f.attrs["n"] == 200
    assert np.array_equal(f["positions"][:], scene[0].positions)
    assert f["positions"].dtype == np.float32 and f["radii"].dtype == np.float32
    assert f["types"].dtype == np.int32
    assert np.array_equal(f["attributes/speed"][:], scene[0].attributes["speed"])


def test_create_refuses_existing(tmp_path: Path) -> None:
    p = tmp_path / "s.zarr"
    ls.create(p, examples.gas(50))
    with pytest.raises(StoreError, match=str(p)):
        ls.create(p, examples.gas(60))
    assert ls.open(p).frame_n(0) == 50
    f = tmp_path / "file.txt"
    f.write_text("x")
    with pytest.raises(StoreError, match="file.txt"):
        ls.create(f, examples.gas(50))
    st = ls.create(p, examples.gas(60), overwrite=True)
    assert st.frame_n(0) == 60
    empty = tmp_path / "empty"
    empty.mkdir()
    assert ls.create(empty, examples.gas(10)).frame_n(0) == 10
    assert not [e for e in os.listdir(tmp_path) if ".tmp-" in e]


def test_open_errors(tmp_path: Path) -> None:
    with pytest.raises(StoreError, match="no such store"):
        ls.open(tmp_path / "missing.zarr")
    (tmp_path / "plain").mkdir()
    with pytest.raises(StoreError, match="not a zarr store"):
        ls.open(tmp_path / "plain")
    zarr.open_group(tmp_path / "other.zarr", mode="w", zarr_format=3).attrs["x"] = 1
    with pytest.raises(StoreError, match="not a luxel store"):
        ls.open(tmp_path / "other.zarr")
    with pytest.raises(StoreError, match="mode"):
        ls.open(tmp_path / "other.zarr", mode="w")
    (tmp_path / "bad.zarr").mkdir()
    (tmp_path / "bad.zarr" / "zarr.json").write_text("{not json")
    with pytest.raises(StoreError, match="corrupt"):
        ls.open(tmp_path / "bad.zarr")
    with pytest.raises(LuxelError):  # the CLI prints any LuxelError as one line
        ls.open(tmp_path / "plain")


def test_open_newer_version(tmp_path: Path) -> None:
    p = tmp_path / "s.zarr"
    ls.create(p, examples.gas(20))
    g = zarr.open_group(p, mode="r+")
    g.attrs["luxel_store_version"] = ls.STORE_VERSION + 1
    g.attrs["luxel_version"] = "9.0.0"
    with pytest.raises(StoreError, match=rf"newer luxel \(9.0.0\).*store version {ls.STORE_VERSION + 1}"
                                         rf".*up to {ls.STORE_VERSION}"):
        ls.open(p)


def test_open_missing_array(tmp_path: Path) -> None:
    import shutil

    p = tmp_path / "s.zarr"
    ls.create(p, Scene([examples.gas(20)[0], examples.gas(30)[0]]))
    shutil.rmtree(p / "frames/00001/radii")
    with pytest.raises(StoreError, match=r"frame 1: required array 'radii' is missing"):
        ls.open(p)


def test_corrupt_chunk_names_frame(tmp_path: Path) -> None:
    p = tmp_path / "s.zarr"
    ls.create(p, examples.gas(20))
    chunk = p / "frames/00000/positions/c/0/0"
    data = bytearray(chunk.read_bytes())
    data[-3] ^= 0xFF
    chunk.write_bytes(bytes(data))
    with pytest.raises(StoreError, match=r"frame 0"):
        ls.open(p).scene[0]


def test_frame_out_of_range(tmp_path: Path) -> None:
    st = ls.create(tmp_path / "s.zarr", examples.gas(20))
    with pytest.raises(StoreError, match="out of range"):
        st.frame_n(3)
    with pytest.raises(StoreError, match="out of range"):
        ls.create(tmp_path / "t.zarr", examples.gas(20), frames=[4])


def test_read_only(tmp_path: Path) -> None:
    ls.create(tmp_path / "s.zarr", examples.gas(20))
    st = ls.open(tmp_path / "s.zarr")
    with pytest.raises(StoreError, match="read-only"):
        st.write_rep(0, "x", {}, {}, {})
    with pytest.raises(StoreError, match="read-only"):
        st.begin_bake(0, {}, n=20, res=4)


def test_create_enospc(tmp_path: Path, monkeypatch) -> None:
    import zarr.storage._local as local

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(local, "_put", full)
    p = tmp_path / "s.zarr"
    with pytest.raises(StoreError, match=rf"{p}.*No space left on device"):
        ls.create(p, examples.gas(20))
    assert not p.exists() and os.listdir(tmp_path) == []


# -- representations -----------------------------------------------------------------------
def test_reps_round_trip(tmp_path: Path) -> None:
    st = ls.create(tmp_path / "s.zarr", Scene([examples.gas(40)[0], examples.gas(30)[0]]))
    assert st.reps(0) == []
    arrays = {"codebook": np.random.default_rng(0).random((8, 4, 4), dtype=np.float32),
              "indices": np.arange(40, dtype=np.uint16) % 8, "empty": np.zeros((0, 3)),
              "mean": np.float64(0.5)}
    st.write_rep(1, "vq", arrays, {"ratio": 4, "method": "exact"},
                 {"psnr": np.float32(41.5), "mse": 1e-4})
    assert st.reps(0) == [] and st.reps(1) == ["vq"]
    back, params, metrics = ls.open(tmp_path / "s.zarr").read_rep(1, "vq")
    assert params == {"ratio": 4, "method": "exact"}
    assert metrics == pytest.approx({"psnr": 41.5, "mse": 1e-4})
    for k, v in arrays.items():
        assert back[k].dtype == np.asarray(v).dtype and np.array_equal(back[k], v)
    g = zarr.open_group(tmp_path / "s.zarr/frames/00001/reps/vq", mode="r")
    assert g.attrs["params"]["ratio"] == 4
    with pytest.raises(StoreError, match="no representation 'pca'.*stored: vq"):
        st.read_rep(1, "pca")
    with pytest.raises(StoreError, match="invalid representation name"):
        st.write_rep(0, "../x", {}, {}, {})
    with pytest.raises(StoreError, match="JSON"):
        st.write_rep(0, "x", {}, {"f": object()}, {})
    assert st.reps(0) == []


def test_rep_replace(tmp_path: Path) -> None:
    st = ls.create(tmp_path / "s.zarr", examples.gas(20))
    st.write_rep(0, "pca", {"a": np.zeros(100), "b": np.ones(3)}, {"k": 4}, {})
    st.write_rep(0, "pca", {"a": np.arange(5)}, {"k": 8}, {})
    arrays, params, _ = st.read_rep(0, "pca")
    assert list(arrays) == ["a"] and np.array_equal(arrays["a"], np.arange(5)) and params == {"k": 8}
    assert sorted(os.listdir(tmp_path / "s.zarr/frames/00000/reps")) == ["pca", "zarr.json"]


def test_rep_failure_keeps_old(tmp_path: Path, monkeypatch) -> None:
    import zarr.storage._local as local

    st = ls.create(tmp_path / "s.zarr", examples.gas(20))
    st.write_rep(0, "pca", {"a": np.arange(5)}, {"k": 4}, {})
    calls = {"n": 0}
    real = local._put

    def fill_up(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] > 2:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(*args, **kwargs)

    monkeypatch.setattr(local, "_put", fill_up)
    with pytest.raises(StoreError, match="No space left"):
        st.write_rep(0, "pca", {"a": np.arange(50), "b": np.ones(4)}, {"k": 8}, {})
    monkeypatch.undo()
    arrays, params, _ = st.read_rep(0, "pca")
    assert params == {"k": 4} and np.array_equal(arrays["a"], np.arange(5))
    assert sorted(os.listdir(tmp_path / "s.zarr/frames/00000/reps")) == ["pca", "zarr.json"]


_CRASH = textwrap.dedent("""
    import os, sys
    import numpy as np
    import luxel.store as ls
    from luxel.store import _fs
    st = ls.open(sys.argv[1], "r+")
    where = sys.argv[2]
    if where == "before-rename":
        _fs.swap_in = lambda *a: os._exit(3)
    else:  # between the two renames of the swap
        real, count = os.rename, [0]
        def rename(src, dst):
            count[0] += 1
            if count[0] == 2:
                os._exit(3)
            real(src, dst)
        os.rename = rename
    st.write_rep(0, "pca", {"a": np.arange(50)}, {"k": 8}, {})
""")


@pytest.mark.parametrize("where", ["before-rename", "between-renames"])
def test_rep_crash_keeps_old(tmp_path: Path, where: str) -> None:
    p = tmp_path / "s.zarr"
    st = ls.create(p, examples.gas(20))
    st.write_rep(0, "pca", {"a": np.arange(5)}, {"k": 4}, {})
    script = tmp_path / "crash.py"
    script.write_text(_CRASH)
    r = subprocess.run([sys.executable, str(script), str(p), where], capture_output=True, text=True)
    assert r.returncode == 3, r.stderr
    reps_dir = p / "frames/00000/reps"
    assert any(e.startswith(".") for e in os.listdir(reps_dir))  # the crash left something
    # A read-only reader still finds the old representation ...
    ro = ls.open(p)
    assert ro.reps(0) == ["pca"]
    arrays, params, _ = ro.read_rep(0, "pca")
    assert params == {"k": 4} and np.array_equal(arrays["a"], np.arange(5))
    # ... and opening for writing cleans up.
    rw = ls.open(p, "r+")
    assert sorted(os.listdir(reps_dir)) == ["pca", "zarr.json"]
    assert rw.read_rep(0, "pca")[1] == {"k": 4}


def test_info(tmp_path: Path) -> None:
    st = ls.create(tmp_path / "s.zarr", Scene([examples.gas(40)[0], examples.gas(30)[0]]))
    w = st.begin_bake(1, {"model": "ao"}, n=30, res=4, chunk_size=16)
    w.write_chunk(0, np.zeros((16, 4, 4), np.float32))
    st.write_rep(0, "pca", {"a": np.arange(5)}, {"k": 4}, {"psnr": 40.0})
    info = st.info()
    json.dumps(info)  # JSON-able, for `luxel info --json`
    assert info["n_frames"] == 2 and info["particles"] == [40, 30]
    assert info["plts_complete"] == [] and info["plts_incomplete"] == [1]
    assert info["frames"][1]["plts"]["chunks_done"] == 1
    assert info["frames"][1]["plts"]["n_chunks"] == 2
    assert info["frames"][0]["plts"] is None
    assert info["frames"][0]["reps"]["pca"]["metrics"] == {"psnr": 40.0}
    assert info["bytes"] > 0 and info["store_version"] == ls.STORE_VERSION
