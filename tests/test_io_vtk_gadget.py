"""VTK particle files (through meshio) and Gadget/AREPO HDF5 snapshots (h5py).

No package we can install ships a VTK particle file or a Gadget snapshot (meshio's test
meshes are not in its wheel; LIGGGHTS writes VTK dumps only when run; yt's and pynbody's
sample snapshots are downloads), so the files here are written by meshio and h5py in the
layouts those codes use.
"""

import numpy as np
import pytest

import luxel
import luxel.io
from luxel.errors import ReadError

meshio = pytest.importorskip("meshio")
h5py = pytest.importorskip("h5py")


def dem_mesh(n=50, seed=0):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 1, (n, 3))
    data = {"radius": rng.uniform(0.01, 0.05, n), "type": rng.integers(1, 3, n),
            "v": rng.normal(size=(n, 3)), "id": np.arange(1, n + 1)}
    return meshio.Mesh(pts, [("vertex", np.arange(n).reshape(-1, 1))], point_data=data)


@pytest.mark.parametrize("suffix,fmt", [(".vtk", "vtk"), (".vtu", "vtu")])
def test_vtk_particles(tmp_path, suffix, fmt):
    m = dem_mesh()
    p = tmp_path / f"dump{suffix}"
    m.write(str(p), file_format=fmt, **({"binary": False} if fmt == "vtk" else {}))
    assert luxel.io.detect(p) == "vtk"
    f = luxel.read(p)[0]
    back = meshio.read(str(p))
    np.testing.assert_allclose(f.positions, back.points, rtol=1e-6)
    np.testing.assert_allclose(f.radii, m.point_data["radius"], rtol=1e-6)
    assert f.type_names == ("1", "2")
    assert f.attributes["v"].shape == (50, 3)


def test_vtk_diameter_and_errors(tmp_path):
    m = meshio.Mesh(np.zeros((2, 2)) + [[0, 0], [1, 1]], [("vertex", np.array([[0], [1]]))],
                    point_data={"Diameter": np.array([0.2, 0.4])})
    p = tmp_path / "flat.vtu"
    m.write(str(p))
    f = luxel.read(p)[0]
    np.testing.assert_allclose(f.radii, [0.1, 0.2])
    np.testing.assert_allclose(f.positions[:, 2], 0)  # 2-D points
    raw = p.read_bytes()
    for k, bad in enumerate([raw[: len(raw) // 2], raw.replace(b"Points", b"Pints")]):
        q = tmp_path / f"bad{k}.vtu"
        q.write_bytes(bad)
        with pytest.raises(ReadError, match=f"bad{k}.vtu"):
            luxel.read(q)


def snapshot(path, arepo=False):
    rng = np.random.default_rng(1)
    with h5py.File(path, "w") as f:
        h = f.create_group("Header")
        h.attrs["NumPart_ThisFile"] = np.array([4, 3, 0, 0, 2, 0], dtype=np.int32)
        h.attrs["MassTable"] = np.array([0, 0.25, 0, 0, 0, 0])
        h.attrs["BoxSize"] = 100.0
        h.attrs["Time"] = 0.5
        h.attrs["Redshift"] = 1.0
        u = f.create_group("Units")
        u.attrs["UnitLength_in_cm"] = 3.085678e21
        for k, n in ((0, 4), (1, 3), (4, 2)):
            g = f.create_group(f"PartType{k}")
            g["Coordinates"] = rng.uniform(0, 100, (n, 3))
            g["ParticleIDs"] = np.arange(n) + 10 * k
            g["Velocities"] = rng.normal(size=(n, 3)).astype(np.float32)
            if k != 1:
                g["Masses"] = np.full(n, 2.0)
            if k == 0:
                if arepo:
                    g["Density"] = np.full(n, 0.5)
                else:
                    g["SmoothingLength"] = np.array([1.0, 2.0, 3.0, 4.0])


def test_gadget_snapshot(tmp_path):
    p = tmp_path / "snap_010.hdf5"
    snapshot(p)
    s = luxel.read(p, radii={"PartType1": 5.0, "PartType4": 0.5})
    f = s[0]
    assert s.metadata["format"] == "gadget" and s.metadata["redshift"] == 1.0
    assert "3.08568e+21" in s.metadata["length_unit"]
    assert f.type_names == ("PartType0", "PartType1", "PartType4") and len(f) == 9
    np.testing.assert_allclose(f.radii, [1, 2, 3, 4, 5, 5, 5, 0.5, 0.5])
    np.testing.assert_allclose(f.attributes["mass"], [2] * 4 + [0.25] * 3 + [2] * 2)  # MassTable for DM
    assert f.attributes["velocity"].shape == (9, 3)
    np.testing.assert_allclose(f.box, [[0, 0, 0], [100, 100, 100]])
    with h5py.File(p) as h:
        np.testing.assert_allclose(f.positions[4:7], h["PartType1/Coordinates"][...], rtol=1e-6)
    dm = luxel.read(p, particle_types=[1], radius=2.0)[0]
    assert len(dm) == 3 and dm.type_names == ("PartType1",)
    with pytest.raises(ReadError, match="no PartType3"):
        luxel.read(p, particle_types=[3])
    with pytest.raises(ReadError, match="type 'PartType1' .* missing from radii="):
        luxel.read(p, radii={"PartType4": 1.0})


def test_arepo_cell_radius(tmp_path):
    p = tmp_path / "snap.hdf5"
    snapshot(p, arepo=True)
    f = luxel.read(p, radius=1.0)[0]
    np.testing.assert_allclose(f.radii[:4], np.cbrt(3 * 2.0 / (4 * np.pi * 0.5)))
    np.testing.assert_allclose(f.radii[4:], 1.0)
