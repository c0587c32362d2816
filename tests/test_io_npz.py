"""NumPy .npz / .npy readers."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import luxel.io
from luxel.errors import LuxelError, ReadError

SETTINGS = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def test_npz_multi_frame(tmp_path):
    rng = np.random.default_rng(0)
    pos = rng.random((4, 5, 3))
    p = tmp_path / "a.npz"
    np.savez(p, positions=pos, diameter=np.full(5, 0.4), types=np.array(list("ABABA")),
             charge=np.arange(5.0), velocity=np.zeros((4, 5, 3)), box=np.array([[0, 0, 0], [1, 1, 1.0]]),
             note=np.array(3))
    s = luxel.io.read(p)
    assert len(s) == 4
    f = s[2]
    np.testing.assert_allclose(f.positions, pos[2], rtol=1e-6)
    np.testing.assert_allclose(f.radii, 0.2)
    assert f.type_names == ("A", "B") and f.types.tolist() == [0, 1, 0, 1, 0]
    assert set(f.attributes) == {"charge", "velocity"} and f.attributes["velocity"].shape == (5, 3)
    np.testing.assert_allclose(f.box, [[0, 0, 0], [1, 1, 1]])


def test_npz_int_types_and_radii_map(tmp_path):
    p = tmp_path / "b.npz"
    np.savez(p, positions=np.zeros((3, 3)), types=np.array([0, 1, 1]), type_names=np.array(["Na", "Cl"]))
    f = luxel.io.read(p, radii={"Na": 1.0, "Cl": 1.8})[0]
    np.testing.assert_allclose(f.radii, [1.0, 1.8, 1.8])
    assert f.type_names == ("Na", "Cl")


def test_npy_memory_mapped(tmp_path, monkeypatch):
    pos = np.random.default_rng(1).random((10, 7, 3))
    p = tmp_path / "traj.npy"
    np.save(p, pos)
    s = luxel.io.read(p, radius=0.5)
    assert len(s) == 10
    np.testing.assert_allclose(s[7].positions, pos[7], rtol=1e-6)
    assert np.all(s[0].radii == 0.5)


@pytest.mark.parametrize("arrays,match", [
    (dict(pos_typo=np.zeros((2, 3))), "no 'positions'"),
    (dict(positions=np.zeros((2, 2))), "shape"),
    (dict(positions=np.zeros((2, 3)), radii=np.ones(3)), "'radii' has shape"),
    (dict(positions=np.full((2, 3), np.nan)), "not finite"),
    (dict(positions=np.zeros((2, 3)), radii=-np.ones(2)), "must be positive"),
])
def test_npz_malformed(tmp_path, arrays, match):
    p = tmp_path / "bad.npz"
    np.savez(p, **arrays)
    with pytest.raises(ReadError, match=match):
        luxel.io.read(p)[0]


@SETTINGS
@given(t=st.integers(1, 3), n=st.integers(1, 6), seed=st.integers(0, 1000))
def test_roundtrip(tmp_path, t, n, seed):
    rng = np.random.default_rng(seed)
    pos, r = rng.normal(size=(t, n, 3)), rng.random(n) + 0.1
    p = tmp_path / "rt.npz"
    np.savez(p, positions=pos, radii=r)
    s = luxel.io.read(p)
    assert len(s) == t
    for k in range(t):
        np.testing.assert_allclose(s[k].positions, pos[k], rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(s[k].radii, r, rtol=1e-6)


@SETTINGS
@given(data=st.data(), suffix=st.sampled_from([".npz", ".npy"]))
def test_truncation_never_crashes(tmp_path, data, suffix):
    p = tmp_path / f"t{suffix}"
    (np.savez if suffix == ".npz" else np.save)(p, **({"positions": np.ones((4, 3))} if suffix == ".npz" else {})) \
        if suffix == ".npz" else np.save(p, np.ones((4, 3)))
    raw = p.read_bytes()
    p.write_bytes(raw[:data.draw(st.integers(0, len(raw) - 1))])
    try:
        assert len(luxel.io.read(p, radius=1.0)[0]) > 0
    except ReadError as exc:
        assert str(p) in str(exc)
    except LuxelError as exc:  # pragma: no cover
        pytest.fail(f"{type(exc).__name__}: {exc}")
