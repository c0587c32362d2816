"""CSV / whitespace table reader."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import luxel.io
from luxel.errors import LuxelError, ReadError

SETTINGS = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
CSV = "# made by hand\n# units: nm\nid,x,y,z,diameter,element,vx,vy,vz,q\n1,0,0,0,1,C,1,2,3,0.5\n2,1,1,1,2,O,4,5,6,-0.5\n"


def test_csv(tmp_path):
    p = tmp_path / "a.csv"
    p.write_text(CSV)
    f = luxel.io.read(p)[0]
    np.testing.assert_allclose(f.positions, [[0, 0, 0], [1, 1, 1]])
    np.testing.assert_allclose(f.radii, [0.5, 1.0])
    assert f.type_names == ("C", "O")
    np.testing.assert_allclose(f.attributes["velocity"], [[1, 2, 3], [4, 5, 6]])
    assert f.attributes["id"].tolist() == [1, 2] and f.attributes["q"].tolist() == [0.5, -0.5]


def test_whitespace_numeric_types(tmp_path):
    p = tmp_path / "b.dat"
    p.write_text("X Y Z type r\n0 0 0 1 0.5\n\n1 1 1 3 0.25\n")
    f = luxel.io.read(p)[0]
    assert f.type_names == ("1", "3") and f.types.tolist() == [0, 1]
    np.testing.assert_allclose(f.radii, [0.5, 0.25])


def test_tsv_radii_by_type(tmp_path):
    p = tmp_path / "c.tsv"
    p.write_text("pos_x\tpos_y\tpos_z\tspecies\n0\t0\t0\tA\n1\t1\t1\tB\n")
    f = luxel.io.read(p, radii={"A": 1.5, "B": 2.5})[0]
    np.testing.assert_allclose(f.radii, [1.5, 2.5])


@pytest.mark.parametrize("text,match", [
    ("", "empty file"),
    ("# only\n# comments\n", "no header"),
    ("a,b,c\n1,2,3\n", "needs x, y and z"),
    ("x,y,z\n", "no rows"),
    ("x,y,z\n1,2,3\n4,5\n", "line 3: expected 3 columns"),
    ("x,y,z\n1,2,3\n4,oops,6\n", "line 3: column 2 is not a number"),
    ("x,y,z,radius\n1,2,3,-1\n", "radius of particle 0 must be positive"),
])
def test_malformed(tmp_path, text, match):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(ReadError, match=match):
        luxel.io.read(p)


rows = st.lists(st.tuples(st.floats(-1e4, 1e4, allow_nan=False, allow_subnormal=False), st.floats(-1e4, 1e4, allow_nan=False, allow_subnormal=False),
                          st.floats(-1e4, 1e4, allow_nan=False, allow_subnormal=False), st.floats(0.001, 100, allow_subnormal=False), st.sampled_from("ABC")),
                min_size=1, max_size=20)


@SETTINGS
@given(rows=rows, sep=st.sampled_from([",", " ", "\t"]))
def test_roundtrip(tmp_path, rows, sep):
    p = tmp_path / "rt.txt"
    p.write_text(sep.join(["x", "y", "z", "radius", "type"]) + "\n"
                 + "".join(sep.join([f"{v:.6f}" for v in r[:4]] + [r[4]]) + "\n" for r in rows))
    f = luxel.io.read(p)[0]
    pos = np.array([r[:3] for r in rows])
    assert np.all(np.abs(f.positions - pos) <= 1e-6 + 2e-7 * max(1.0, np.abs(pos).max()))
    np.testing.assert_allclose(f.radii, [r[3] for r in rows], rtol=1e-5, atol=1e-6)
    assert [f.type_names[t] for t in f.types] == [r[4] for r in rows]


@SETTINGS
@given(data=st.data(), junk=st.sampled_from(["abc", "", "nan", "1e999", "\x00", "ü", "\n", ",", "#"]))
def test_corruption_never_crashes(tmp_path, data, junk):
    text = CSV
    if data.draw(st.booleans()):
        text = text[:data.draw(st.integers(0, len(text) - 1))]
    else:
        tokens = text.split(",")
        tokens[data.draw(st.integers(0, len(tokens) - 1))] = junk
        text = ",".join(tokens)
    p = tmp_path / "c.csv"
    p.write_text(text)
    try:
        assert len(luxel.io.read(p, radius=1.0)[0]) > 0
    except ReadError as exc:
        assert str(p) in str(exc)
    except LuxelError as exc:  # pragma: no cover
        pytest.fail(f"{type(exc).__name__}: {exc}")
