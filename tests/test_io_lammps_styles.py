"""LAMMPS data files of the LAMMPS distribution itself (tests/data/lammps, see its README):
the atom style is inferred without a hint, and positions and types are those LAMMPS reads.

The expected numbers were printed by LAMMPS 2025.7.22 (the ``lammps`` wheel) reading each file
with the atom style of its example input script: the number of atoms, the sum of the
unwrapped positions (x + image flags * box length) and the unwrapped position and type of
the atom with the smallest id.
"""

from pathlib import Path

import numpy as np
import pytest

import luxel
import luxel.io
from luxel.errors import ReadError

DATA = Path(__file__).parent / "data" / "lammps"

# file: (style luxel reports, atoms, sum of unwrapped positions, first atom, its type)
LAMMPS = {
    "data.ch4": ("full", 5, [-45.831, 10.259, 0.0], [-9.166, 2.052, 0.0], 1),
    "data.NaCl": ("charge", 8, [4.0, 4.0, 4.0], [0.25, 0.25, 0.25], 2),
    "data.h_atom.ang": ("electron", 4, [0.529178, 0.0, 0.0], [0.0, 0.0, 0.0], 1),
    "data.duplex1": ("hybrid bond ellipsoid", 10, [1.098886, -3.667334, 16.454951],
                     [-0.337414523, -0.437088354, 0.645068504], 1),
    "Data_wall": ("ellipsoid", 1, [30.0, 30.0, 50.0], [30.0, 30.0, 50.0], 1),
    "data.rhodo.200": ("full", 200, [-316.382036, -931.498312, -5500.5754], [-6.80572, -9.10264, -32.2296], 27),
    "data.chute.200": ("sphere", 200, [234275.910661, 1492.478588, 2935.9905], [1339.4061, 6.46569, 14.5438], 1),
    "data.squares": ("body", 2, [13.0, 11.0, 0.0], [4.0, 5.0, 0.0], 1),
}


def unwrapped(f):
    p = f.positions.astype(np.float64)
    if "image" in f.attributes:
        p = p + f.attributes["image"] * (f.box[1] - f.box[0])
    return p


@pytest.mark.parametrize("name", sorted(LAMMPS))
def test_same_as_lammps(name):
    style, n, total, first, type0 = LAMMPS[name]
    s = luxel.read(DATA / name, radius=0.5)
    f = s[0]
    assert s.metadata["atom_style"] == style
    assert len(f) == n
    p = unwrapped(f)
    np.testing.assert_allclose(p.sum(axis=0), total, rtol=1e-6, atol=1e-4)
    np.testing.assert_allclose(p[0], first, rtol=1e-6, atol=1e-5)
    assert f.type_names[f.types[0]] == str(type0)


def test_no_hint_was_needed():
    """None of these files names its style (data.duplex1 says 'hybrid', not the sub-styles)."""
    for name in LAMMPS:
        assert luxel.read(DATA / name, radius=0.5).metadata["atom_style_inferred"]


def test_rhodo_full_with_bonds():
    f = luxel.read(DATA / "data.rhodo.200", radius=1.0)[0]
    assert f.type_names == tuple(str(k) for k in range(1, 69))  # 68 atom types
    assert {"molecule", "charge", "mass", "velocity", "image"} <= set(f.attributes)
    assert f.attributes["charge"].min() < 0 < f.attributes["charge"].max()
    np.testing.assert_allclose(f.attributes["mass"][:2], [14.007, 1.008])  # types 27 and 2


def test_chute_sphere_radii_and_angular_velocity():
    f = luxel.read(DATA / "data.chute.200")[0]  # diameters in the file: no radius needed
    np.testing.assert_allclose(f.radii, 0.5)
    np.testing.assert_allclose(f.attributes["diameter"], 1.0)
    assert f.attributes["velocity"].shape == (200, 3) == f.attributes["angular_velocity"].shape


def test_ellipsoid_radius_is_volume_equivalent():
    f = luxel.read(DATA / "data.duplex1", radius=9.0)[0]
    shape = f.attributes["shape"]
    np.testing.assert_allclose(f.radii, np.cbrt(shape.prod(axis=1)) / 2, rtol=1e-6)
    assert f.attributes["quaternion"].shape == (10, 4)


def test_mesont_radius_and_spin_layout():
    f = luxel.read(DATA / "data.bundle")[0]
    np.testing.assert_allclose(f.radii, 6.785)
    np.testing.assert_allclose(f.positions[1], [0, 0, 20])  # "2 1 1 1 3 5860.43 6.785 20 0 0 0 20 0 0 0"
    s = luxel.read(DATA / "initial.iron_spin", radius=1.0)  # "Atoms # spin", the 2022 layout
    assert s.metadata["atom_style"] == "spin-2022"
    np.testing.assert_allclose(np.linalg.norm(s[0].attributes["spin"], axis=1), 1.0, rtol=1e-6)


def test_ambiguous_names_candidates(tmp_path):
    """data.chute without its Velocities could be sphere, peri, ...: the error says which."""
    text = (DATA / "data.chute.200").read_text()
    p = tmp_path / "novel.data"
    p.write_text(text[:text.index("Velocities")])
    with pytest.raises(ReadError, match=r"cannot tell the atom style from 10 columns \(.*sphere.*\); "
                                        r"add '# style' after 'Atoms' or pass atom_style="):
        luxel.read(p)
    assert luxel.read(p, atom_style="sphere").metadata["atom_style"] == "sphere"


@pytest.mark.parametrize("option,match", [
    ("hybrid", "hybrid: cannot tell the sub-styles"),
    ("hybrid sphere dipole", "has 11 columns"),
    ("peri", None),
    ("nonsense", "not supported"),
])
def test_atom_style_option(option, match):
    p = DATA / "data.chute.200"
    if match is None:
        assert luxel.read(p, radius=1.0, atom_style=option).metadata["atom_style"] == option
    else:
        with pytest.raises(ReadError, match=match):
            luxel.read(p, atom_style=option)


def test_hybrid_option_reads_subcolumns(tmp_path):
    rows = "1 1 0.5 0.5 0.5 2.0 1.0 -1.0 0 0 1\n2 1 1.5 1.5 1.5 1.0 1.0 1.0 1 0 0\n"
    p = tmp_path / "h.data"
    p.write_text(f"t\n\n2 atoms\n1 atom types\n0 2 xlo xhi\n0 2 ylo yhi\n0 2 zlo zhi\n\nAtoms\n\n{rows}")
    f = luxel.read(p, atom_style="hybrid sphere dipole")[0]
    np.testing.assert_allclose(f.radii, [1.0, 0.5])
    np.testing.assert_allclose(f.attributes["charge"], [-1.0, 1.0])
    np.testing.assert_allclose(f.attributes["dipole"], [[0, 0, 1], [1, 0, 0]])


@pytest.mark.parametrize("name", ["data.rhodo.200", "data.duplex1", "data.bundle"])
def test_corrupt_copies_give_one_clear_error(tmp_path, name):
    raw = (DATA / name).read_bytes()
    cuts = [raw[: len(raw) // 2], raw.replace(b"\n\n", b"\n", 3), raw.replace(b" 1 ", b" x ", 1),
            raw[:200] + b"\x00\xff" + raw[200:]]
    for k, bad in enumerate(cuts):
        p = tmp_path / f"bad{k}.data"
        p.write_bytes(bad)
        try:
            luxel.read(p, radius=1.0)[0]
        except ReadError as exc:
            assert str(p) in str(exc)


def test_gzipped_data_file(tmp_path):
    import gzip

    p = tmp_path / "data.rhodo.200.gz"
    p.write_bytes(gzip.compress((DATA / "data.rhodo.200").read_bytes()))
    assert luxel.io.detect(p) == "lammps-data"
    f = luxel.read(p, radius=1.0)[0]
    np.testing.assert_allclose(unwrapped(f).sum(axis=0), LAMMPS["data.rhodo.200"][2], rtol=1e-6)
    p.write_bytes(p.read_bytes()[:300])
    with pytest.raises(ReadError, match="data.rhodo.200.gz"):
        luxel.read(p, radius=1.0, format="lammps-data")
