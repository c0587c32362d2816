"""Bake bookkeeping in the store: resume, quantisation, params mismatch, kill -9, threads, ENOSPC."""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import textwrap
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import luxel.store as ls
from luxel.scene import examples
from luxel.store import StoreError

N, RES, CS = 1000, 8, 64          # 16 chunks, the last one short (40 particles)
PARAMS = {"model": "ao", "samples": 32, "seed": 0}


def textures_for(k: int, start: int, stop: int, res: int = RES) -> np.ndarray:
    """Deterministic test textures for chunk k: values in [0, 1], a block of exact zeros."""
    rng = np.random.default_rng(1000 + k)
    t = rng.random((stop - start, res, res), dtype=np.float32)
    t[:, : res // 4] = 0.0
    return t


def _store(tmp_path: Path, n: int = N) -> ls.Store:
    return ls.create(tmp_path / "s.zarr", examples.gas(n, seed=5))


def _bake_all(w: ls.BakeWriter, chunks=None) -> None:
    for k in (w.pending() if chunks is None else chunks):
        w.write_chunk(k, textures_for(k, *w.chunk_range(k)))


def _expected(n: int = N) -> np.ndarray:
    out = np.empty((n, RES, RES), np.float32)
    for k in range(-(-n // CS)):
        s, e = k * CS, min(n, (k + 1) * CS)
        out[s:e] = textures_for(k, s, e)
    return out


def test_resume_after_dropping_writer(tmp_path: Path) -> None:
    st = _store(tmp_path)
    w = st.begin_bake(0, PARAMS, n=N, res=RES, chunk_size=CS)
    assert w.n_chunks == 16 and not w.resumed and w.pending() == list(range(16))
    assert w.chunk_range(15) == (960, 1000)
    written = [0, 3, 4, 15]
    _bake_all(w, written)
    del w                                           # "crash": no finish
    st2 = ls.open(tmp_path / "s.zarr", "r+")
    with pytest.raises(StoreError, match=r"frame 0 has an incomplete bake: 4 of 16 chunks done; "
                                         r"run `luxel bake` again to finish"):
        st2.plts(0)
    baked = st2.plts(0, allow_incomplete=True)
    tex, params, mask = baked.textures, baked.params, baked.done
    assert params == PARAMS and mask.shape == (N,) and mask.sum() == 3 * CS + 40
    assert not tex[~mask].any()
    w2 = st2.begin_bake(0, PARAMS, n=N, res=RES, chunk_size=CS)
    assert w2.resumed
    assert w2.pending() == [k for k in range(16) if k not in written]
    _bake_all(w2)
    w2.finish()
    baked = ls.open(tmp_path / "s.zarr").plts(0)
    tex, params = baked.textures, baked.params
    ref = _expected()
    assert tex.dtype == np.float32 and tex.shape == (N, RES, RES)
    assert np.abs(tex - ref).max() <= 1.0 / 510 + 1e-7
    assert np.all(tex[ref == 0] == 0.0)             # zeros stay exactly zero
    assert np.all(tex[ref > 1 / 510] > 0)           # and only values below half a step become zero
    info = st2.plt_status(0)
    assert info["complete"] and info["finished"] and info["chunks_done"] == 16


def test_uint8_scale_and_clipping(tmp_path: Path) -> None:
    st = _store(tmp_path, n=10)
    w = st.begin_bake(0, PARAMS, n=10, res=2, scale=2.5, chunk_size=10)
    t = np.linspace(0, 3.0, 40, dtype=np.float32).reshape(10, 2, 2)
    w.write_chunk(0, t)
    w.finish()
    tex = st.plts(0).textures
    inside = t <= 2.5
    assert np.abs(tex - t)[inside].max() <= 2.5 / 510 + 1e-6
    assert np.all(tex[~inside] == np.float32(2.5))  # above scale: clipped
    assert tex.flat[0] == 0.0


def test_float16(tmp_path: Path) -> None:
    st = _store(tmp_path)
    w = st.begin_bake(0, PARAMS, n=N, res=RES, dtype="float16", chunk_size=CS)
    _bake_all(w)
    w.finish()
    tex = st.plts(0).textures
    ref = _expected()
    assert np.array_equal(tex, ref.astype(np.float16).astype(np.float32))
    assert ls.open(tmp_path / "s.zarr").plt_status(0)["dtype"] == "float16"


def test_bad_textures(tmp_path: Path) -> None:
    st = _store(tmp_path, n=10)
    w = st.begin_bake(0, PARAMS, n=10, res=2, chunk_size=5)
    with pytest.raises(StoreError, match="shape"):
        w.write_chunk(0, np.zeros((4, 2, 2), np.float32))
    with pytest.raises(StoreError, match="NaN"):
        w.write_chunk(0, np.full((5, 2, 2), np.nan, np.float32))
    with pytest.raises(StoreError, match="negative"):
        w.write_chunk(0, np.full((5, 2, 2), -1, np.float32))
    with pytest.raises(StoreError, match="out of range"):
        w.write_chunk(2, np.zeros((5, 2, 2), np.float32))
    with pytest.raises(StoreError, match="not written"):
        w.finish()
    assert w.pending() == [0, 1]
    with pytest.raises(StoreError, match="dtype"):
        st.begin_bake(0, PARAMS, n=10, res=2, dtype="float32")
    with pytest.raises(StoreError, match="has 10"):
        st.begin_bake(0, PARAMS, n=11, res=2)


def test_params_mismatch_and_force(tmp_path: Path) -> None:
    st = _store(tmp_path)
    w = st.begin_bake(0, PARAMS, n=N, res=RES, chunk_size=CS)
    _bake_all(w, [0, 1, 2])
    asked = dict(PARAMS, samples=64)
    with pytest.raises(StoreError, match=r"store has ao bake with samples=32; you asked samples=64; "
                                         r"pass force=True to discard it"):
        st.begin_bake(0, asked, n=N, res=RES, chunk_size=CS)
    with pytest.raises(StoreError, match=r"chunk_size=64.*chunk_size=128"):
        st.begin_bake(0, PARAMS, n=N, res=RES, chunk_size=128)
    with pytest.raises(StoreError, match=r"res=8.*res=16"):
        st.begin_bake(0, PARAMS, n=N, res=16, chunk_size=CS)
    # Same params in another key order and with a tuple for a list: still the same bake.
    same = st.begin_bake(0, {"seed": 0, "samples": 32, "model": "ao"}, n=N, res=RES, chunk_size=CS)
    assert same.resumed and len(same.pending()) == 13
    w2 = st.begin_bake(0, asked, n=N, res=RES, chunk_size=CS, force=True)
    assert not w2.resumed and w2.pending() == list(range(16))   # old flags gone with old textures
    baked = st.plts(0, allow_incomplete=True)
    params, mask = baked.params, baked.done
    assert params == asked and not mask.any()
    fd = tmp_path / "s.zarr/frames/00000"
    assert sorted(os.listdir(fd / "plts")) == ["done", "textures", "zarr.json"]
    assert not [e for e in os.listdir(fd) if e.startswith(".")]


def test_concurrent_write_chunk(tmp_path: Path) -> None:
    st = _store(tmp_path)
    w = st.begin_bake(0, PARAMS, n=N, res=RES, chunk_size=CS)
    with ThreadPoolExecutor(2) as pool:
        list(pool.map(lambda k: w.write_chunk(k, textures_for(k, *w.chunk_range(k))), range(16)))
    w.finish()
    tex = st.plts(0).textures
    ref = _expected()
    assert np.array_equal(tex, (np.rint(ref.astype(np.float64) * 255) / 255).astype(np.float32))


def test_enospc_keeps_done_chunks(tmp_path: Path, monkeypatch) -> None:
    import zarr.storage._local as local

    st = _store(tmp_path)
    w = st.begin_bake(0, PARAMS, n=N, res=RES, chunk_size=CS)
    _bake_all(w, [0, 1])
    real = local._put

    def disk_full(path, *args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(local, "_put", disk_full)
    with pytest.raises(StoreError, match=rf"{tmp_path / 's.zarr'}.*chunk 2.*No space left on device"):
        w.write_chunk(2, textures_for(2, *w.chunk_range(2)))

    # The disk fills between the texture chunk and its flag: the chunk must not count as done.
    calls = {"n": 0}

    def full_after_one(path, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] > 1:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return real(path, *args, **kwargs)

    monkeypatch.setattr(local, "_put", full_after_one)
    with pytest.raises(StoreError, match="No space left"):
        w.write_chunk(3, textures_for(3, *w.chunk_range(3)))
    monkeypatch.undo()
    w2 = ls.open(tmp_path / "s.zarr", "r+").begin_bake(0, PARAMS, n=N, res=RES, chunk_size=CS)
    assert w2.pending() == list(range(2, 16))
    baked = ls.open(tmp_path / "s.zarr").plts(0, allow_incomplete=True)
    tex, mask = baked.textures, baked.done
    assert mask.sum() == 2 * CS
    assert np.abs(tex[: 2 * CS] - _expected()[: 2 * CS]).max() <= 1 / 510 + 1e-7
    assert not tex[2 * CS:].any()      # chunk 3's texture was written, but is not trusted


_KILLED = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, sys.argv[2])
    import luxel.store as ls
    from test_store_bake import PARAMS, N, RES, CS, textures_for
    st = ls.open(sys.argv[1], "r+")
    w = st.begin_bake(0, PARAMS, n=N, res=RES, chunk_size=CS)
    print("ready", flush=True)
    while True:                      # rewrite chunks forever, until killed
        for k in range(w.n_chunks):
            w.write_chunk(k, textures_for(k, *w.chunk_range(k)))
            print(k, flush=True)
            time.sleep(0.0005)
""")


def test_sigkill_mid_bake(tmp_path: Path) -> None:
    st = _store(tmp_path)
    st.begin_bake(0, PARAMS, n=N, res=RES, chunk_size=CS)   # the child resumes this bake
    script = tmp_path / "bake_child.py"
    script.write_text(_KILLED)
    ref = _expected()
    rng = np.random.default_rng(0)
    for attempt in range(3):
        # A fresh bake each time, so that the child dies with part of the chunks flagged.
        st.begin_bake(0, PARAMS, n=N, res=RES, chunk_size=CS, force=True)
        proc = subprocess.Popen([sys.executable, str(script), str(tmp_path / "s.zarr"),
                                 str(Path(__file__).parent)],
                                stdout=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "ready"
        n_lines = 0
        stop_after = int(rng.integers(2, 12))
        while n_lines < stop_after:
            assert proc.stdout.readline()
            n_lines += 1
        time.sleep(float(rng.uniform(0, 0.004)))                   # somewhere mid-write
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        proc.stdout.close()
        assert proc.returncode == -signal.SIGKILL
        st2 = ls.open(tmp_path / "s.zarr", "r+")
        baked = st2.plts(0, allow_incomplete=True)
        tex, mask = baked.textures, baked.done
        assert mask.any()
        # Every flagged chunk holds exactly the quantised textures that were written.
        q = (np.rint(ref.astype(np.float64) * 255) / 255).astype(np.float32)
        assert np.array_equal(tex[mask], q[mask])
        # Resume and finish: bit-for-bit the uninterrupted result.
        w = st2.begin_bake(0, PARAMS, n=N, res=RES, chunk_size=CS)
        assert w.resumed
        _bake_all(w)
        w.finish()
        assert np.array_equal(st2.plts(0).textures, q)


def test_crash_while_starting_bake(tmp_path: Path, monkeypatch) -> None:
    """A failure while building a new plts group leaves the old bake (flags and textures) intact."""
    from luxel.store import _fs

    st = _store(tmp_path)
    w = st.begin_bake(0, PARAMS, n=N, res=RES, chunk_size=CS)
    _bake_all(w, [0, 1])

    def boom(*args):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(_fs, "swap_in", boom)
    with pytest.raises(StoreError, match="No space left"):
        st.begin_bake(0, dict(PARAMS, samples=64), n=N, res=RES, chunk_size=CS, force=True)
    monkeypatch.undo()
    w2 = st.begin_bake(0, PARAMS, n=N, res=RES, chunk_size=CS)
    assert w2.resumed and w2.pending() == list(range(2, 16))
    assert not [e for e in os.listdir(tmp_path / "s.zarr/frames/00000") if e.startswith(".")]


def test_prepass_lifecycle_and_full_disk(tmp_path: Path, monkeypatch) -> None:
    import zarr.storage._local as local

    st = _store(tmp_path)
    w = st.begin_bake(0, PARAMS, n=N, res=RES, chunk_size=CS, prepass=True)
    assert w.has_prepass and w.prepass_pending() == list(range(16))
    with pytest.raises(StoreError, match="pre-pass has 16 of 16 chunks not written"):
        w.read_prepass()
    for k in range(15):
        w.write_prepass_chunk(k, textures_for(k, *w.chunk_range(k)))
    with pytest.raises(StoreError, match="NaN"):
        s, e = w.chunk_range(15)
        w.write_prepass_chunk(15, np.full((e - s, RES, RES), np.nan, np.float32))

    def disk_full(path, *args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(local, "_put", disk_full)
    with pytest.raises(StoreError, match=r"prepass.*pre-pass chunk 15.*No space left on device"):
        w.write_prepass_chunk(15, textures_for(15, *w.chunk_range(15)))
    monkeypatch.undo()
    # Another process resumes: 15 chunks kept, float16 values read back as written.
    w2 = ls.open(tmp_path / "s.zarr", "r+").begin_bake(0, PARAMS, n=N, res=RES, chunk_size=CS,
                                                        prepass=True)
    assert w2.resumed and w2.prepass_pending() == [15]
    w2.write_prepass_chunk(15, textures_for(15, *w2.chunk_range(15)))
    pre = w2.read_prepass()
    # What the store gives back is what the in-memory bake feeds its gather (bake.as_prepass),
    # bit for bit: resumed and uninterrupted bakes read the same pre-pass.
    from luxel.baking import as_prepass

    tiny = _expected() * 1e-9  # below float16's range: 0 in both
    np.testing.assert_array_equal(pre, as_prepass(_expected()))
    np.testing.assert_array_equal(as_prepass(tiny), np.zeros_like(tiny))
    _bake_all(w2, range(16))
    w2.finish()
    assert not (tmp_path / "s.zarr" / "frames" / "00000" / "plts" / "prepass").exists()
    assert ls.open(tmp_path / "s.zarr").plt_status(0)["complete"]
