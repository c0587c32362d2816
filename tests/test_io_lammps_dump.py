"""LAMMPS text dump reader: samples, scaled/triclinic boxes, round-trips, corruption, laziness."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import luxel.io
from luxel.errors import LuxelError, ReadError

SETTINGS = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def write_dump(path, frames, columns="id type x y z radius"):
    """frames: list of (step, ids, types, positions, radii); rows written in the given order."""
    cols = columns.split()
    with open(path, "w") as fh:
        for step, ids, types, pos, r in frames:
            fh.write(f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{len(ids)}\n")
            fh.write("ITEM: BOX BOUNDS pp pp pp\n-1e3 1e3\n-1e3 1e3\n-1e3 1e3\n")
            fh.write(f"ITEM: ATOMS {columns}\n")
            for i in range(len(ids)):
                val = {"id": f"{ids[i]}", "type": f"{types[i]}", "x": f"{pos[i,0]:.6f}", "y": f"{pos[i,1]:.6f}",
                       "z": f"{pos[i,2]:.6f}", "radius": f"{r[i]:.6f}"}
                fh.write(" ".join(val[c] for c in cols) + "\n")


SAMPLE = """ITEM: TIMESTEP
100
ITEM: NUMBER OF ATOMS
3
ITEM: BOX BOUNDS pp pp pp
0 10
0 20
0 30
ITEM: ATOMS id type xs ys zs vx vy vz diameter
3 2 0.5 0.5 0.5 1 2 3 1.0
1 1 0.1 0.1 0.1 4 5 6 0.6
2 1 0.2 0.2 0.2 7 8 9 0.8
ITEM: TIMESTEP
200
ITEM: NUMBER OF ATOMS
2
ITEM: BOX BOUNDS xy xz yz pp pp pp
0 12 2
0 10 0
0 10 0
ITEM: ATOMS id type xs ys zs
2 1 0.5 0.5 0
1 2 0 0 0
"""


def test_sample(tmp_path):
    p = tmp_path / "a.lammpstrj"
    p.write_text(SAMPLE)
    s = luxel.io.read(p)
    assert len(s) == 2 and s.metadata["timesteps"] == [100, 200]
    f = s[0]
    np.testing.assert_allclose(f.positions, [[1, 2, 3], [2, 4, 6], [5, 10, 15]])
    np.testing.assert_allclose(f.radii, [0.3, 0.4, 0.5])
    assert f.attributes["id"].tolist() == [1, 2, 3]
    np.testing.assert_allclose(f.attributes["velocity"], [[4, 5, 6], [7, 8, 9], [1, 2, 3]])
    assert f.types.tolist() == [0, 0, 1] and f.type_names == ("1", "2")
    np.testing.assert_allclose(f.box, [[0, 0, 0], [10, 20, 30]])
    g = s[1]  # triclinic: bounding box 0..12 in x, real box 0..10 with tilt xy = 2
    np.testing.assert_allclose(g.box, [[0, 0, 0], [12, 10, 10]])
    np.testing.assert_allclose(g.positions, [[0, 0, 0], [5 + 1, 5, 0]])


def test_unwrapped_and_radii_by_type(tmp_path):
    p = tmp_path / "b.dump"
    p.write_text("ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\n"
                 "ITEM: ATOMS id type xu yu zu\n1 1 1.5 0 0\n2 2 -0.5 0 0\n")
    f = luxel.io.read(p, radii={1: 0.1, 2: 0.2})[0]
    np.testing.assert_allclose(f.positions[:, 0], [1.5, -0.5])
    np.testing.assert_allclose(f.radii, [0.1, 0.2])
    with pytest.raises(ReadError, match="'2'.*missing"):
        luxel.io.read(p, radii={1: 0.1})[0]


@pytest.mark.parametrize("edit,match", [
    (lambda t: t.replace("ITEM: NUMBER OF ATOMS\n3", "ITEM: NUMBER OF ATOMS\n4"), "frame 0, line 13: file ends early"),
    (lambda t: t.replace("ITEM: NUMBER OF ATOMS\n3", "ITEM: NUMBER OF ATOMS\n2"), "frame 0, line 12: more atom lines"),
    (lambda t: t.replace("1 1 0.1 0.1", "1 1 0.1 x"), "frame 0, line 11: column 4 is not a number"),
    (lambda t: t.replace("1 1 0.1 0.1 0.1", "1 1 0.1 0.1"), "frame 0, line 11: expected 9 columns"),
    (lambda t: t.replace("0 20\n", "0 abc\n"), "frame 0, line 7: bad box bounds"),
    (lambda t: t[:-10], "frame 1"),
    (lambda t: "", "empty file"),
    (lambda t: "hello\n" + t, "not a LAMMPS dump"),
])
def test_malformed(tmp_path, edit, match):
    p = tmp_path / "bad.lammpstrj"
    p.write_text(edit(SAMPLE))
    with pytest.raises(ReadError, match=match):
        for f in luxel.io.read(p):
            pass


def test_lazy_frame_50_only(tmp_path, monkeypatch):
    rng = np.random.default_rng(2)
    frames = [(k * 10, np.arange(1, 11), np.ones(10, int), rng.random((10, 3)), np.full(10, 0.5)) for k in range(100)]
    p = tmp_path / "traj.dump"
    write_dump(p, frames)
    from luxel.io import lammps_dump
    calls = []
    real = lammps_dump._parse_frame
    monkeypatch.setattr(lammps_dump, "_parse_frame", lambda *a: calls.append(a[2]) or real(*a))
    s = luxel.io.read(p)
    assert len(s) == 100 and s.metadata["timesteps"][50] == 500
    np.testing.assert_allclose(s[50].positions, frames[50][3], atol=1e-6)
    assert calls == [50]


def test_corrupt_frame_10_does_not_block_50(tmp_path):
    frames = [(k, [1, 2], [1, 1], np.full((2, 3), float(k)), [1, 1]) for k in range(100)]
    p = tmp_path / "traj.dump"
    write_dump(p, frames)
    text = p.read_text().replace("ITEM: TIMESTEP\n10\nITEM: NUMBER OF ATOMS\n2", "ITEM: TIMESTEP\n10\nITEM: NUMBER OF ATOMS\nx")
    p.write_text(text)
    s = luxel.io.read(p)
    assert s[50].positions[0, 0] == 50
    with pytest.raises(ReadError, match="frame 10"):
        s[10]


def test_one_million_atoms_fast(tmp_path):
    import time
    n = 1_000_000
    rng = np.random.default_rng(0)
    p = tmp_path / "big.lammpstrj"
    with open(p, "w") as fh:
        fh.write(f"ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n{n}\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\n"
                 "ITEM: ATOMS id type x y z\n")
        np.savetxt(fh, np.column_stack([rng.permutation(n) + 1, np.ones(n), rng.random((n, 3))]),
                   fmt=["%d", "%d", "%.5f", "%.5f", "%.5f"])
    t = time.perf_counter()
    f = luxel.io.read(p, radius=0.001)[0]
    assert len(f) == n and f.attributes["id"][0] == 1
    assert time.perf_counter() - t < 10


records = st.integers(1, 6).flatmap(lambda n: st.tuples(
    st.integers(0, 10**9),
    st.permutations(list(range(1, n + 1))),
    st.lists(st.integers(1, 4), min_size=n, max_size=n),
    st.lists(st.tuples(*[st.floats(-999, 999, allow_nan=False, allow_subnormal=False)] * 3), min_size=n, max_size=n),
    st.lists(st.floats(0.01, 5, allow_subnormal=False), min_size=n, max_size=n)))


@SETTINGS
@given(frames=st.lists(records, min_size=1, max_size=4))
def test_roundtrip_sorted_by_id(tmp_path, frames):
    data = [(s, np.array(i), np.array(t), np.array(p), np.array(r)) for s, i, t, p, r in frames]
    p = tmp_path / "rt.lammpstrj"
    write_dump(p, data)
    scene = luxel.io.read(p)
    assert scene.metadata["timesteps"] == [d[0] for d in data]
    for f, (_, ids, types, pos, r) in zip(scene, data):
        o = np.argsort(ids)
        assert f.attributes["id"].tolist() == ids[o].tolist()
        assert np.all(np.abs(f.positions - pos[o]) <= 1e-6 + 2e-7 * max(1.0, np.abs(pos[o]).max()))
        np.testing.assert_allclose(f.radii, r[o], rtol=1e-5, atol=1e-6)
        assert [f.type_names[t] for t in f.types] == [str(t) for t in types[o]]


def _check(p):
    try:
        for f in luxel.io.read(p, radius=1.0):
            assert len(f) > 0
    except ReadError as exc:
        assert str(p) in str(exc)
    except LuxelError as exc:  # pragma: no cover
        pytest.fail(f"{type(exc).__name__}: {exc}")


@SETTINGS
@given(data=st.data())
def test_truncation_never_crashes(tmp_path, data):
    p = tmp_path / "t.lammpstrj"
    p.write_text(SAMPLE)
    p.write_bytes(SAMPLE.encode()[:data.draw(st.integers(0, len(SAMPLE) - 1))])
    _check(p)


@SETTINGS
@given(data=st.data(), junk=st.sampled_from(["abc", "1.2.3", "", "nan", "--", "1e999", "\x00", "ü", "\n"]))
def test_field_junk_never_crashes(tmp_path, data, junk):
    tokens = SAMPLE.split(" ")
    tokens[data.draw(st.integers(0, len(tokens) - 1))] = junk
    p = tmp_path / "j.lammpstrj"
    p.write_text(" ".join(tokens))
    _check(p)


@SETTINGS
@given(raw=st.binary(max_size=300))
def test_random_bytes(tmp_path, raw):
    p = tmp_path / "r.lammpstrj"
    p.write_bytes(b"ITEM: TIMESTEP\n" + raw)
    _check(p)
