"""HDF5 / H5MD reader."""

import numpy as np
import pytest

h5py = pytest.importorskip("h5py")

import luxel.io  # noqa: E402
from luxel.errors import LuxelError, ReadError  # noqa: E402


def test_h5md_layout(tmp_path):
    p = tmp_path / "traj.h5"
    pos = np.random.default_rng(0).random((5, 4, 3))
    with h5py.File(p, "w") as f:
        g = f.create_group("particles/all")
        g["position/value"] = pos
        g["position/step"] = np.arange(5)
        g["species/value"] = np.array([[0, 1, 1, 0]] * 5)
        g["velocity/value"] = np.ones((5, 4, 3))
        g["radius"] = np.full(4, 0.25)
    s = luxel.io.read(p)
    assert len(s) == 5 and s.metadata["positions"] == "/particles/all/position/value"
    f = s[3]
    np.testing.assert_allclose(f.positions, pos[3], rtol=1e-6)
    np.testing.assert_allclose(f.radii, 0.25)
    assert f.types.tolist() == [0, 1, 1, 0]
    np.testing.assert_allclose(f.attributes["velocity"], 1)


def test_options_and_string_types(tmp_path):
    p = tmp_path / "b.hdf5"
    with h5py.File(p, "w") as f:
        f["data/xyz"] = np.arange(12.0).reshape(4, 3)
        f["data/kind"] = np.array([b"A", b"B", b"A", b"A"])
        f["data/d"] = np.full(4, 3.0)
        f["data/charge"] = np.arange(4.0)
    s = luxel.io.read(p, positions="/data/xyz", types="data/kind", diameter="/data/d")
    f = s[0]
    assert f.type_names == ("A", "B") and f.types.tolist() == [0, 1, 0, 0]
    np.testing.assert_allclose(f.radii, 1.5)
    assert "charge" in f.attributes
    with pytest.raises(ReadError, match="no positions dataset"):
        luxel.io.read(p)
    with pytest.raises(ReadError, match="no such dataset"):
        luxel.io.read(p, positions="/nope")


def test_corrupt(tmp_path):
    p = tmp_path / "c.h5"
    with h5py.File(p, "w") as f:
        f["positions"] = np.zeros((3, 3))
    raw = p.read_bytes()
    for cut in (10, len(raw) // 2):
        p.write_bytes(raw[:cut])
        with pytest.raises(ReadError, match=str(p)):
            luxel.io.read(p, radius=1.0)[0]
    try:
        p.write_bytes(raw[:8] + np.random.default_rng(0).bytes(len(raw) - 8))
        luxel.io.read(p, radius=1.0)[0]
    except ReadError:
        pass
    except LuxelError as exc:  # pragma: no cover
        pytest.fail(str(exc))
