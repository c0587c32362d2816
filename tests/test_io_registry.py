"""The reader registry: formats(), suffixes, sniffing, options, the radius rules."""

import logging

import numpy as np
import pytest

import luxel.io
from luxel.errors import ReadError

XYZ = "2\ncomment\nC 0 0 0\nO 1 1 1\n"
DUMP = ("ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\n"
        "ITEM: ATOMS id type x y z\n1 1 0.5 0.5 0.5\n")
DATA = "title\n\n1 atoms\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\n0 1 zlo zhi\n\nAtoms # atomic\n\n1 1 0 0 0\n"
TABLE = "x y z\n1 2 3\n"


def test_formats_listed():
    fm = luxel.io.formats()
    assert {"npz", "npy", "xyz", "lammps-dump", "lammps-data", "gsd", "hdf5", "table"} <= set(fm)
    assert ".xyz" in fm["xyz"] and ".csv" in fm["table"]


@pytest.mark.parametrize("name,text,fmt", [
    ("a.txt", XYZ, "xyz"), ("noext", XYZ, "xyz"), ("a.dat", DUMP, "lammps-dump"), ("a.xyz", DUMP, "lammps-dump"),
    ("a", DATA, "lammps-data"), ("a.txt", DATA, "lammps-data"), ("a.dump", TABLE, "table"), ("a.txt", TABLE, "table"),
])
def test_sniffing(tmp_path, name, text, fmt):
    p = tmp_path / name
    p.write_text(text)
    assert luxel.io.detect(p) == fmt
    assert len(luxel.io.read(p, radius=1.0)[0]) >= 1


def test_sniff_binary(tmp_path):
    p = tmp_path / "arrays.bin"
    np.savez(p.with_suffix(".npz"), positions=np.zeros((2, 3)))
    p.with_suffix(".npz").rename(p)
    assert luxel.io.detect(p) == "npz"
    q = tmp_path / "pos.bin"
    np.save(q.with_suffix(".npy"), np.zeros((2, 3)))
    q.with_suffix(".npy").rename(q)
    assert luxel.io.detect(q) == "npy"


def test_errors(tmp_path):
    with pytest.raises(ReadError, match="no such file"):
        luxel.io.read(tmp_path / "missing.xyz")
    junk = tmp_path / "junk"
    junk.write_bytes(np.random.default_rng(0).bytes(200))
    with pytest.raises(ReadError, match="supported formats: .*xyz"):
        luxel.io.read(junk)
    empty = tmp_path / "empty"
    empty.write_bytes(b"")
    with pytest.raises(ReadError, match="empty file"):
        luxel.io.read(empty)
    p = tmp_path / "a.xyz"
    p.write_text(XYZ)
    with pytest.raises(ReadError, match="unknown format 'mol2'.*supported"):
        luxel.io.read(p, format="mol2")
    with pytest.raises(ReadError, match="unknown option"):
        luxel.io.read(p, atom_style="full")
    with pytest.raises(ReadError, match="radius= must be a positive"):
        luxel.io.read(p, radius=-1)
    with pytest.raises(ReadError, match="is a directory"):
        luxel.io.read(tmp_path)


def test_format_forced(tmp_path):
    p = tmp_path / "thing.bin"
    p.write_text(TABLE)
    assert len(luxel.io.read(p, format="table", radius=1)[0]) == 1
    with pytest.raises(ReadError, match="line 1"):
        luxel.io.read(p, format="xyz")[0]


def test_radius_rules(tmp_path, caplog):
    p = tmp_path / "a.xyz"
    p.write_text(XYZ)
    with caplog.at_level(logging.WARNING, logger="luxel.io"):
        s = luxel.io.read(p)
        s[0]
    assert caplog.text.count("no radii in") == 1 and "pass radius= or radii=" in caplog.text
    assert np.all(s[0].radii == 1)
    assert np.all(luxel.io.read(p, radius=2)[0].radii == 2)
    np.testing.assert_allclose(luxel.io.read(p, radii={"C": 1, "O": 3}, radius=2)[0].radii, [1, 3])
    np.testing.assert_allclose(luxel.io.read(p, radii={0: 1, 1: 3})[0].radii, [1, 3])  # by type index
    with pytest.raises(ReadError, match="'O'"):
        luxel.io.read(p, radii={"C": 1})[0]


def test_lammps_int_keys_are_type_names(tmp_path):
    p = tmp_path / "a.dump"
    p.write_text(DUMP.replace("NUMBER OF ATOMS\n1", "NUMBER OF ATOMS\n2") + "2 2 0 0 0\n")
    np.testing.assert_allclose(luxel.io.read(p, radii={1: 0.1, 2: 0.2})[0].radii, [0.1, 0.2])
    with pytest.raises(ReadError, match="'2'"):
        luxel.io.read(p, radii={1: 0.1})[0]  # key 1 is type "1", not type index 1


def test_where_names_file_and_frame(tmp_path):
    p = tmp_path / "a.xyz"
    p.write_text("1\n\nC 0 0 0\n1\n\nC nan 0 0\n")
    s = luxel.io.read(p, radius=1)
    assert str(p) in s[0].where and "frame 0" in s[0].where
    with pytest.raises(ReadError, match="frame 1"):
        s[1]
