"""Scene and Frame: validation, immutability, laziness; the seeded examples."""

import numpy as np
import pytest

from luxel.errors import SceneError
from luxel.scene import Frame, Scene, examples


def test_frame_coerces_and_broadcasts():
    f = Frame([[0, 0, 0], [1, 2, 3]], 0.5)
    assert f.positions.dtype == np.float32 and f.positions.shape == (2, 3)
    assert f.radii.dtype == np.float32 and np.all(f.radii == 0.5)
    assert f.types.dtype == np.int32 and np.all(f.types == 0)
    assert f.type_names == ("1",)
    assert len(f) == 2


@pytest.mark.parametrize("pos, radii, match", [
    (np.zeros((0, 3)), 1.0, "empty"),
    ([[0, 0, np.nan]], 1.0, "particle 0 is not finite"),
    ([[0, 0, 0], [np.inf, 0, 0]], 1.0, "particle 1 is not finite"),
    ([[0, 0, 0]], 0.0, "radius of particle 0 must be positive"),
    ([[0, 0, 0], [1, 1, 1]], [1.0, -2.0], "radius of particle 1"),
    ([[0, 0, 0], [1, 1, 1]], [1.0, np.nan], "radius of particle 1"),
    ([[0, 0, 0], [1, 1, 1]], [1.0, 1.0, 1.0], r"shape \(2,\)"),
    ([[0, 0]], 1.0, r"shape \(N, 3\)"),
    ([["a", "b", "c"]], 1.0, "not numeric"),
])
def test_frame_validation(pos, radii, match):
    with pytest.raises(SceneError, match=match):
        Frame(pos, radii, where="test.xyz, frame 3")


def test_error_names_where():
    with pytest.raises(SceneError, match=r"test\.xyz, frame 3"):
        Frame([[0, 0, np.nan]], 1.0, where="test.xyz, frame 3")


def test_types_attributes_validation():
    with pytest.raises(SceneError, match="types must have shape"):
        Frame([[0, 0, 0]], types=[0, 1])
    with pytest.raises(SceneError, match="no name"):
        Frame([[0, 0, 0], [1, 1, 1]], types=[0, 2], type_names=["a", "b"])
    with pytest.raises(SceneError, match="attribute 'v'"):
        Frame([[0, 0, 0]], attributes={"v": [1, 2]})
    with pytest.raises(SceneError, match="integers"):
        Frame([[0, 0, 0]], types=[0.5])


def test_immutable_and_does_not_freeze_caller_arrays():
    p = np.zeros((3, 3), np.float32)
    r = np.ones(3, np.float32)
    a = np.arange(3.0)
    f = Frame(p, r, attributes={"a": a})
    assert p.flags.writeable and r.flags.writeable and a.flags.writeable
    for arr in (f.positions, f.radii, f.types, f.attributes["a"]):
        with pytest.raises(ValueError):
            arr[0] = 1
    with pytest.raises(TypeError):
        f.attributes["b"] = a  # type: ignore[index]
    p[0, 0] = 5  # the frame holds its own copy
    assert f.positions[0, 0] == 0
    with pytest.raises(AttributeError):
        f.positions = p  # type: ignore[misc]


def test_scene_frames_and_lazy_loading():
    calls = []

    def load(k):
        calls.append(k)
        return Frame(np.full((k + 1, 3), float(k)), 1.0)

    s = Scene.lazy(100, load, source="fake", cache_size=2)
    assert len(s) == 100 and s.is_lazy and calls == []
    assert len(s[50]) == 51 and calls == [50]
    s[50]
    assert calls == [50]  # cached
    assert len(s[-1]) == 100
    with pytest.raises(IndexError):
        s[100]
    with pytest.raises(SceneError):
        Scene([])
    with pytest.raises(SceneError, match="not a luxel.Frame"):
        Scene([np.zeros((3, 3))])  # type: ignore[list-item]
    eager = Scene([Frame([[0, 0, 0]]), Frame([[0, 0, 0], [1, 1, 1]])])
    assert [len(f) for f in eager] == [1, 2]  # N may change between frames


def test_lazy_loader_errors_propagate():
    def load(k):
        return Frame([[0, 0, np.nan]], where=f"x.dump, frame {k}")

    s = Scene.lazy(3, load)
    with pytest.raises(SceneError, match="x.dump, frame 2"):
        s[2]


def test_examples():
    c = examples.cube4()[0]
    assert len(c) == 64
    assert np.allclose(np.unique(c.positions[:, 0]), [-3, -1, 1, 3])
    d = np.linalg.norm(c.positions[:, None] - c.positions[None], axis=2)
    assert np.isclose(np.sort(d, axis=1)[:, 1].min(), 2.0)  # touching unit spheres
    assert len(examples.cube4_hollow()[0]) == 56
    for k in range(9):
        s = examples.cube4_inserted(k, seed=k)[0]
        assert len(s) == 56 + k and int(s.types.sum()) == k
    with pytest.raises(SceneError):
        examples.cube4_inserted(9)
    b = examples.cracked_block(90, 90, 64)[0]
    assert 480_000 < len(b) < 518_400  # ~0.5M, the crack removes a few percent
    b2 = examples.cracked_block(20, 20, 12, seed=3)[0]
    assert np.array_equal(b2.positions, examples.cracked_block(20, 20, 12, seed=3)[0].positions)
    top = b2.positions[:, 2] > b2.positions[:, 2].max() - 0.5
    assert top.sum() < 400  # the crack is open at the top
    g = examples.gas(5000, 0.2, seed=1)[0]
    lo, hi = g.box
    assert np.isclose(5000 * 4 / 3 * np.pi / np.prod(hi - lo), 0.2)
    assert set(g.type_names) == {"A", "B"} and "speed" in g.attributes
    cl = examples.clusters(20_000, 5)[0]
    assert len(cl) == 20_000
