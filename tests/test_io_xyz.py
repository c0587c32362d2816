"""XYZ / extended XYZ reader: samples, round-trips, corruption, laziness."""

import logging

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import luxel.io
from luxel.errors import LuxelError, ReadError

SETTINGS = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
ELEMENTS = ["H", "C", "N", "O", "Ar"]


def write_xyz(path, frames, ext=False):
    """frames: list of (elements, positions (N,3), radii (N,) or None)."""
    with open(path, "w") as fh:
        for k, (el, pos, r) in enumerate(frames):
            fh.write(f"{len(pos)}\n")
            if ext:
                props = "species:S:1:pos:R:3" + (":radius:R:1" if r is not None else "")
                fh.write(f'Lattice="10 0 0 0 11 0 0 0 12" Properties={props} step={k}\n')
            else:
                fh.write(f"frame {k}\n")
            for i in range(len(pos)):
                extra = f" {r[i]:.6f}" if (ext and r is not None) else ""
                fh.write(f"{el[i]} {pos[i,0]:.6f} {pos[i,1]:.6f} {pos[i,2]:.6f}{extra}\n")


def read_all(path, **kw):
    s = luxel.io.read(path, **kw)
    return s, [f for f in s]


def test_plain_multi_frame(tmp_path, caplog):
    p = tmp_path / "a.xyz"
    p.write_text("3\ncomment\nAr 0 0 0\nNe 1 1 1\nAr 2 2 2.5\n2\nsecond\nNe 5 5 5\nNe 6 6 6\n")
    with caplog.at_level(logging.WARNING, logger="luxel.io"):
        s, fr = read_all(p)
    assert "no radii in" in caplog.text and "radius 1.0" in caplog.text
    assert len(s) == 2 and s.is_lazy
    np.testing.assert_allclose(fr[0].positions[2], [2, 2, 2.5])
    assert fr[0].type_names == ("Ar", "Ne") and fr[0].types.tolist() == [0, 1, 0]
    assert fr[1].type_names == ("Ne",) and len(fr[1]) == 2
    assert np.all(fr[0].radii == 1.0)


def test_radii_by_element_and_missing(tmp_path):
    p = tmp_path / "a.xyz"
    p.write_text("2\n\nC 0 0 0\nO 1 1 1\n")
    f = luxel.io.read(p, radii={"C": 0.7, "O": 0.6})[0]
    np.testing.assert_allclose(f.radii, [0.7, 0.6])
    with pytest.raises(ReadError, match="'O'.*missing from radii"):
        luxel.io.read(p, radii={"C": 0.7})[0]
    assert np.all(luxel.io.read(p, radius=0.3)[0].radii == np.float32(0.3))


def test_extended(tmp_path):
    p = tmp_path / "a.extxyz"
    p.write_text(
        '2\nLattice="10 0 0 0 11 0 0 0 12" Properties=species:S:1:pos:R:3:diameter:R:1:velo:R:3:Z:I:1:fixed:L:1 '
        'pbc="T T T" energy=-1.5\n'
        "C 0 0 0 1.0 1 2 3 6 T\nH 1 1 1 0.5 4 5 6 1 F\n")
    f = luxel.io.read(p)[0]
    np.testing.assert_allclose(f.radii, [0.5, 0.25])
    np.testing.assert_allclose(f.attributes["velocity"], [[1, 2, 3], [4, 5, 6]])
    assert f.attributes["Z"].tolist() == [6, 1] and f.attributes["Z"].dtype.kind == "i"
    assert f.attributes["fixed"].tolist() == [True, False]
    np.testing.assert_allclose(f.box, [[0, 0, 0], [10, 11, 12]])
    assert f.type_names == ("C", "H")


def test_extended_bad_properties(tmp_path):
    p = tmp_path / "a.xyz"
    p.write_text('1\nProperties=species:S:1:pos:R\nC 0 0 0\n')
    with pytest.raises(ReadError, match="line 2"):
        luxel.io.read(p)[0]


@pytest.mark.parametrize("text,match", [
    ("", "empty file"),
    ("3\nc\nAr 0 0 0\nAr 1 1 1\n", "frame 0, line 5: file ends early"),
    ("2\nc\nAr 0 0 0\nAr 1 x 1\n", "frame 0, line 4: column 3 is not a number"),
    ("2\nc\nAr 0 0 0\nAr 1 1\n", "line 4: expected 4 columns, found 3"),
    ("1\nc\nAr 0 0 0\nAr 1 1 1\n", "frame 1, line 4: expected the atom count"),
    ("x\nc\nAr 0 0 0\n", "line 1"),
])
def test_malformed(tmp_path, text, match):
    p = tmp_path / "bad.xyz"
    p.write_text(text)
    with pytest.raises(ReadError, match=match):
        read_all(p)


def test_corrupt_later_frame_keeps_earlier(tmp_path):
    p = tmp_path / "a.xyz"
    p.write_text("1\nc\nAr 0 0 0\n1\nc\nAr 0 zz 0\n1\nc\nAr 2 2 2\n")
    s = luxel.io.read(p)
    assert len(s) == 3
    assert s[0].positions[0, 0] == 0 and s[2].positions[0, 0] == 2
    with pytest.raises(ReadError, match="frame 1, line 6"):
        s[1]


def test_lazy_only_requested_frame_parsed(tmp_path):
    rng = np.random.default_rng(1)
    frames = [(["Ar"] * 20, rng.random((20, 3)), None) for _ in range(100)]
    p = tmp_path / "big.xyz"
    write_xyz(p, frames)
    lines = p.read_text().split("\n")
    lines[10 * 22 + 5] = "Ar not a number 0"  # corrupt frame 10
    p.write_text("\n".join(lines))
    s = luxel.io.read(p, radius=0.1)
    assert len(s) == 100
    np.testing.assert_allclose(s[50].positions, frames[50][1], atol=1e-6)
    with pytest.raises(ReadError, match="frame 10"):
        s[10]


positions = st.integers(1, 8).flatmap(lambda n: st.tuples(
    st.lists(st.sampled_from(ELEMENTS), min_size=n, max_size=n),
    st.lists(st.tuples(*[st.floats(-1e3, 1e3, allow_nan=False, allow_subnormal=False)] * 3), min_size=n, max_size=n),
    st.lists(st.floats(0.01, 10, allow_subnormal=False), min_size=n, max_size=n)))


@SETTINGS
@given(frames=st.lists(positions, min_size=1, max_size=4), ext=st.booleans())
def test_roundtrip(tmp_path, frames, ext):
    data = [(el, np.array(p), np.array(r)) for el, p, r in frames]
    p = tmp_path / "rt.xyz"
    write_xyz(p, data, ext=ext)
    s = luxel.io.read(p, radius=1.0)
    assert len(s) == len(data)
    for f, (el, pos, r) in zip(s, data):
        assert np.all(np.abs(f.positions - pos) <= 1e-6 + 2e-7 * max(1.0, np.abs(pos).max()))
        assert [f.type_names[t] for t in f.types] == el
        if ext:
            np.testing.assert_allclose(f.radii, r, rtol=1e-5, atol=1e-6)
            np.testing.assert_allclose(f.box, [[0, 0, 0], [10, 11, 12]])


def _sample(tmp_path):
    rng = np.random.default_rng(0)
    p = tmp_path / "s.xyz"
    write_xyz(p, [(["C", "O", "H"], rng.random((3, 3)), rng.random(3) + 0.1) for _ in range(3)], ext=True)
    return p


def _must_fail_cleanly(p, **kw):
    try:
        for f in luxel.io.read(p, radius=1.0, **kw):
            assert len(f) > 0
    except ReadError as exc:
        assert str(p) in str(exc)
    except LuxelError as exc:  # pragma: no cover - only ReadError is expected
        pytest.fail(f"{type(exc).__name__}: {exc}")


@SETTINGS
@given(data=st.data())
def test_truncation_never_crashes(tmp_path, data):
    p = _sample(tmp_path)
    raw = p.read_bytes()
    cut = data.draw(st.integers(0, len(raw) - 1))
    p.write_bytes(raw[:cut])
    _must_fail_cleanly(p)


@SETTINGS
@given(data=st.data(), junk=st.sampled_from(["abc", "1.2.3", "", "nan", "-", "1e999", "\x00", "é"]))
def test_field_junk_never_crashes(tmp_path, data, junk):
    p = _sample(tmp_path)
    tokens = p.read_text().split(" ")
    i = data.draw(st.integers(0, len(tokens) - 1))
    tokens[i] = junk
    p.write_text(" ".join(tokens))
    _must_fail_cleanly(p)


@SETTINGS
@given(raw=st.binary(min_size=0, max_size=300))
def test_random_bytes(tmp_path, raw):
    p = tmp_path / "junk.xyz"
    p.write_bytes(raw)
    _must_fail_cleanly(p)
