"""Baking into a store: resume after kill -9 and Ctrl-C, bit for bit; parameter changes."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import zarr

import luxel
from luxel.baking import AmbientOcclusion, DiffuseInterreflection, bake, bake_to_store
from luxel.scene import examples
from luxel.store import StoreError, create
from luxel.store import open as open_store

SCENE_ARGS = (9, 9, 6)


def _input(tmp_path):
    f = examples.cracked_block(*SCENE_ARGS, seed=1)[0]
    path = tmp_path / "in.npz"
    np.savez(path, positions=f.positions, radii=f.radii)
    return path


def _sigint_default():
    # A test run started in the background by a shell without job control inherits SIGINT
    # ignored, and Python then installs no KeyboardInterrupt handler: the child would shrug
    # off the Ctrl-C this test sends. Give it the default disposition, as in a terminal.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _cli(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "luxel.cli", *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_sigint_default, **kw)


def _wait_chunks(store_path, at_least, timeout=240):
    t0 = time.time()
    while time.time() - t0 < timeout:
        try:
            st = open_store(store_path)
            s = st.plt_status(0)
            if s is not None and s["chunks_done"] >= at_least:
                return s["chunks_done"]
        except StoreError:
            pass
        time.sleep(0.05)
    raise AssertionError("the bake did not progress")


def _prepass_done(store_path) -> int:
    d = store_path / "frames" / "00000" / "plts" / "prepass"
    try:
        return int(np.sum(zarr.open_group(d, mode="r")["done"][...]))
    except Exception:  # not there yet
        return 0


def _wait_prepass(store_path, at_least, timeout=240):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if (k := _prepass_done(store_path)) >= at_least:
            return k
        time.sleep(0.05)
    raise AssertionError("the pre-pass did not progress")


# The DI bake is a gather: a pre-pass over every particle, then the final pass; a kill in
# either must resume to the same bits.
@pytest.mark.parametrize("sig, phase", [(signal.SIGKILL, "final"), (signal.SIGINT, "final"),
                                        (signal.SIGKILL, "pre-pass")])
def test_interrupted_bake_resumes_bit_for_bit(tmp_path, sig, phase):
    inp = _input(tmp_path)
    out = tmp_path / "out.zarr"
    args = ["bake", inp, "-o", out, "--model", "di", "--bounces", "2", "--samples", "8",
            "--chunk-size", "16", "--threads", "1", "-q"]
    proc = _cli(*args)
    if phase == "final":
        done = _wait_chunks(out, 3)
    else:
        pre = _wait_prepass(out, 3)
        done = 0
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode != 0
    if sig == signal.SIGINT:
        assert "interrupted" in err and "Traceback" not in err
    st = open_store(out)
    status = st.plt_status(0)
    assert done <= status["chunks_done"] < status["n_chunks"]
    if phase == "pre-pass":
        assert pre <= _prepass_done(out)
    with pytest.raises(StoreError, match="incomplete bake"):
        st.plts(0)
    # Run the same command again: it finishes, and equals an uninterrupted bake.
    r = _cli(*args)
    _, err = r.communicate(timeout=600)
    assert r.returncode == 0, err
    baked = open_store(out).plts(0)
    got, params = baked.textures, baked.params
    ref = tmp_path / "ref.zarr"
    create(ref, luxel.read(inp))
    bake_to_store(ref, DiffuseInterreflection(bounces=2), samples=8, chunk_size=64, progress=False)
    want = open_store(ref).plts(0).textures
    np.testing.assert_array_equal(got, want)
    # ... and the in-memory bake, up to the 8-bit quantisation.
    mem = bake(luxel.read(inp), DiffuseInterreflection(bounces=2), samples=8, progress=False).textures
    assert np.abs(got - mem).max() <= 0.5 / 255 + 1e-6


def test_other_parameters_need_force(tmp_path, capsys):
    from luxel.cli import main

    inp = _input(tmp_path)
    out = tmp_path / "out.zarr"
    assert main(["bake", str(inp), "-o", str(out), "--samples", "4", "-q"]) == 0
    before = open_store(out).plts(0).textures
    assert main(["bake", str(inp), "-o", str(out), "--samples", "8", "-q"]) == 1
    assert "use --force" in capsys.readouterr().err
    again = open_store(out).plts(0).textures
    np.testing.assert_array_equal(before, again)  # nothing lost
    assert main(["bake", str(inp), "-o", str(out), "--samples", "8", "--force", "-q"]) == 0
    baked = open_store(out).plts(0)
    t, params = baked.textures, baked.params
    assert params["samples"] == 8 and not np.array_equal(t, before)


def test_store_from_another_input_is_refused(tmp_path, capsys):
    from luxel.cli import main

    inp = _input(tmp_path)
    out = tmp_path / "out.zarr"
    assert main(["bake", str(inp), "-o", str(out), "--samples", "2", "-q"]) == 0
    other = tmp_path / "other.npz"
    f = examples.gas(50, 0.1)[0]
    np.savez(other, positions=f.positions, radii=f.radii)
    assert main(["bake", str(other), "-o", str(out), "--samples", "2", "-q"]) == 1
    assert "another" in capsys.readouterr().err


def test_bake_in_place_and_multiple_frames(tmp_path):
    from luxel.cli import main

    s = luxel.Scene([examples.cracked_block(4, 4, 3, seed=k)[0] for k in range(3)])
    st = create(tmp_path / "s.zarr", s)
    del st
    assert main(["bake", str(tmp_path / "s.zarr"), "--frames", "1:3", "--samples", "2",
                 "--model", "ao", "--res", "8", "-q"]) == 0
    st = open_store(tmp_path / "s.zarr")
    assert st.plt_status(0) is None
    for k in (1, 2):
        baked = st.plts(k)
        t, p = baked.textures, baked.params
        assert t.shape == (len(s[k]), 8, 8)
        ref = bake(s[k], AmbientOcclusion(), resolution=8, samples=2, progress=False).textures
        assert np.abs(t - ref).max() <= 0.5 / 255 + 1e-6


def test_float16_storage(tmp_path):
    s = examples.cube4()
    st = create(tmp_path / "s.zarr", s)
    bake_to_store(st, AmbientOcclusion(), resolution=8, samples=4, dtype="float16", progress=False)
    t = open_store(tmp_path / "s.zarr").plts(0).textures
    ref = bake(s, AmbientOcclusion(), resolution=8, samples=4, progress=False).textures
    np.testing.assert_allclose(t, ref, atol=1e-3)
    assert np.array_equal(t == 0, ref == 0)  # no light stays exactly zero
