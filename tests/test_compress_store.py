"""luxel.compress.compress_store / load_rep: representations of baked PLTs in a real store."""

import errno
import shutil

import numpy as np
import pytest

import luxel.store as ls
import luxel.store._reps as reps_mod
from luxel.baking import AmbientOcclusion, bake_to_store
from luxel.compress import (PCA, VQ, CompressError, Culled, compress_store, cull, load_rep, pca,
                            rep_name, synthetic, vq)
from luxel.scene import Scene, examples
from luxel.store import StoreError


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    """A small AO bake of the cracked block (358 particles, 8 samples), made once."""
    p = tmp_path_factory.mktemp("baked") / "cb.zarr"
    st = ls.create(p, examples.cracked_block(8, 8, 6))
    bake_to_store(st, AmbientOcclusion(), 16, 8, 0, progress=False, chunk_size=128)
    return p


@pytest.fixture
def store(baked, tmp_path):
    """A private copy of the baked store, open r+."""
    p = tmp_path / "cb.zarr"
    shutil.copytree(baked, p)
    return ls.open(p, "r+")


def _gas_store(path, ns=(200,)):
    return ls.create(path, Scene([examples.gas(n, seed=i)[0] for i, n in enumerate(ns)]))


def _write_plts(st, k, textures, dtype="uint8", chunks=None):
    """Write (N, res, res) textures as the PLTs of frame k (only `chunks` of them if given)."""
    n, res = len(textures), textures.shape[-1]
    w = st.begin_bake(k, {"model": "test"}, n=n, res=res, dtype=dtype, chunk_size=64)
    for c in (w.pending() if chunks is None else chunks):
        s, e = w.chunk_range(c)
        w.write_chunk(c, textures[s:e])
    if chunks is None:
        w.finish()


def _listing(st, k=0):
    return sorted(p.name for p in (st.frame_dir(k) / "reps").iterdir())


def test_round_trip_equals_in_memory(store):
    res = compress_store(store, pca=8, vq=4, progress=False)
    assert store.reps(0) == ["cull", "pca8", "vq4"]
    assert [r["name"] for r in res["reps"]] == ["cull", "pca8", "vq4"]
    assert res["frames"] == [0] and res["store"] == str(store.path)
    baked = store.plts(0)
    t, bake_params = baked.textures, baked.params

    c = load_rep(store.path, 0, "cull")
    assert isinstance(c, Culled)
    assert np.array_equal(c.decode(), t)                       # bit for bit the stored PLTs
    arrays, params, metrics = store.read_rep(0, "cull")
    assert arrays["textures"].dtype == np.uint8                # kept in the PLTs' encoding
    assert metrics["bytes_per_particle"] == pytest.approx((t.size + (len(t) + 7) // 8 + 8) / len(t))
    assert params["plts"]["params"] == bake_params

    p = load_rep(store, 0, "pca8")
    mem = pca(t, k=8, coefficients="uint8")
    assert isinstance(p, PCA) and p.coefficients.dtype == np.uint8
    assert np.array_equal(p.decode(), mem.decode())
    assert p.metrics.psnr == pytest.approx(mem.metrics.psnr)
    assert p.metrics.bytes_per_particle == mem.metrics.bytes_per_particle

    v = load_rep(store, 0, "vq4")
    vmem = vq(t, ratio=4, method="fast", codebook="uint8")
    assert isinstance(v, VQ) and v.method == "fast" and v.size == vmem.size
    assert np.array_equal(v.decode(), vmem.decode())
    assert v.metrics.mse == pytest.approx(vmem.metrics.mse)
    _, vparams, _ = store.read_rep(0, "vq4")
    assert vparams["ratio"] == 4.0 and vparams["name"] == "vq4"

    info = store.info()["frames"][0]["reps"]
    assert set(info) == {"cull", "pca8", "vq4"} and info["cull"]["metrics"]["psnr"] == "inf"


def test_names():
    assert rep_name("cull") == "cull"
    assert rep_name("pca", 8) == "pca8" and rep_name("pca", 8, "float16") == "pca8-f16"
    assert rep_name("vq", 4.0) == "vq4" and rep_name("vq", 2.5) == "vq2.5"


def test_float16_plts_black_textures_exact_vq(tmp_path):
    st = _gas_store(tmp_path / "g.zarr", ns=(200, 150))
    t0 = synthetic.textures(200, seed=1)
    t1 = synthetic.textures(150, seed=2)
    _write_plts(st, 0, t0, dtype="float16")
    _write_plts(st, 1, t1)
    res = compress_store(st, frames=[1, 0], pca=4, pca_coefficients="float16", vq=8,
                         vq_method="exact", progress=False)
    assert res["frames"] == [1, 0]
    for k in (0, 1):
        t = st.plts(k).textures
        assert st.reps(k) == ["cull", "pca4-f16", "vq8"]
        c = load_rep(st, k, "cull")
        assert np.array_equal(c.decode(), t)
        assert c.fraction_removed == pytest.approx(cull(t).fraction_removed)
        assert c.fraction_removed > 0
        assert np.array_equal(load_rep(st, k, "pca4-f16").decode(),
                              pca(t, 4, coefficients="float16").decode())
        v = load_rep(st, k, "vq8")
        assert v.method == "exact" and v.zero_code
        assert np.array_equal(v.decode(), vq(t, ratio=8, codebook="uint8").decode())
    assert st.read_rep(0, "cull")[0]["textures"].dtype == np.float16


def test_rerun_replaces_atomically(store):
    compress_store(store, vq=4, cull=False, progress=False)
    first = load_rep(store, 0, "vq4")
    assert first.method == "fast"
    compress_store(store, vq=4, vq_method="exact", cull=False, progress=False)
    second = load_rep(store, 0, "vq4")
    assert second.method == "exact"
    assert store.read_rep(0, "vq4")[1]["method"] == "exact"
    assert _listing(store) == ["vq4", "zarr.json"]           # no temporary or old copies
    t = store.plts(0).textures
    assert np.array_equal(second.decode(), vq(t, ratio=4, codebook="uint8").decode())


def test_failed_write_keeps_old_rep(store, monkeypatch):
    compress_store(store, pca=8, cull=False, progress=False)
    before = load_rep(store, 0, "pca8").decode()
    real = reps_mod.write_array
    calls = []

    def failing(group, name, data, **kw):
        calls.append(name)
        if len(calls) == 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(group, name, data, **kw)

    monkeypatch.setattr(reps_mod, "write_array", failing)
    with pytest.raises(StoreError, match="No space left"):
        compress_store(store, pca=8, cull=False, progress=False)
    monkeypatch.undo()
    assert np.array_equal(load_rep(store, 0, "pca8").decode(), before)
    assert _listing(store) == ["pca8", "zarr.json"]


def test_all_black_frame(tmp_path):
    st = _gas_store(tmp_path / "g.zarr", ns=(100, 80))
    t0 = synthetic.textures(100, seed=3)
    _write_plts(st, 0, t0)
    _write_plts(st, 1, np.zeros((80, 16, 16), np.float32))
    # cull alone works on an all-black frame
    compress_store(st, frames=1, progress=False)
    c = load_rep(st, 1, "cull")
    assert c.fraction_removed == 1.0 and np.array_equal(c.decode(), np.zeros((80, 16, 16)))
    old0 = None
    for what, kw in (("pca K=4", {"pca": 4}), ("vq 4:1", {"vq": 4})):
        with pytest.raises(CompressError) as e:
            compress_store(st, progress=False, **kw)
        msg = str(e.value)
        assert f"{st.path}, frame 1: {what}" in msg and "all textures are black" in msg
        assert "use cull" in msg and "nothing was written" in msg
        # frame 0 (before the failing frame) got its representation; frame 1 kept its cull
        assert st.reps(1) == ["cull"]
        assert np.array_equal(load_rep(st, 1, "cull").decode(), np.zeros((80, 16, 16)))
        if old0 is None:
            old0 = st.reps(0)
    assert st.reps(0) == ["cull", "pca4", "vq4"] and old0 == ["cull", "pca4"]


def test_codebook_larger_than_textures(tmp_path):
    st = _gas_store(tmp_path / "g.zarr", ns=(64,))
    _write_plts(st, 0, np.full((64, 16, 16), 0.5, np.float32))   # one distinct texture
    compress_store(st, progress=False)
    with pytest.raises(CompressError, match=r"frame 0: vq 2:1 \(fast\): codebook size 32 exceeds "
                                            r"the number of distinct textures 1"):
        compress_store(st, vq=2, progress=False)
    assert st.reps(0) == ["cull"]


def test_k_larger_than_res2(store):
    compress_store(store, pca=4, cull=False, progress=False)
    with pytest.raises(CompressError, match=r"frame 0: pca K=257 is larger than res\*res=256"):
        compress_store(store, pca=257, progress=False)
    assert store.reps(0) == ["pca4"]
    assert load_rep(store, 0, "pca4").k == 4


def test_no_plts_and_incomplete(tmp_path):
    st = _gas_store(tmp_path / "g.zarr", ns=(100, 100))
    with pytest.raises(StoreError, match="no frame has PLTs; run `luxel bake` first"):
        compress_store(st, progress=False)
    with pytest.raises(StoreError, match="frame 1 has no PLTs"):
        compress_store(st, frames=1, progress=False)
    _write_plts(st, 0, synthetic.textures(100, seed=0), chunks=[0])   # 1 of 2 chunks
    with pytest.raises(StoreError, match="frame 0 has an incomplete bake: 1 of 2 chunks"):
        compress_store(st.path, pca=4, progress=False)
    with pytest.raises(StoreError, match="out of range"):
        compress_store(st, frames=5, progress=False)
    assert st.reps(0) == [] and st.reps(1) == []


def test_bad_requests(store):
    for kw, msg in [({"pca": 0}, "pca must be a positive integer"),
                    ({"pca": 2.5}, "pca must be a positive integer"),
                    ({"vq": 0.5}, "vq ratio must be >= 1"),
                    ({"vq": float("nan")}, "vq ratio must be >= 1"),
                    ({"vq": 4, "vq_method": "kmeans"}, "vq_method"),
                    ({"pca": 4, "pca_coefficients": "int4"}, "pca_coefficients"),
                    ({"cull": False}, "nothing to do")]:
        with pytest.raises(CompressError, match=msg):
            compress_store(store, progress=False, **kw)
    with pytest.raises(StoreError, match="read-only"):
        compress_store(ls.open(store.path), pca=4, progress=False)
    with pytest.raises(StoreError, match=r"no representation 'pca8' \(stored: none\)"):
        load_rep(store, 0, "pca8")
    assert store.reps(0) == []
