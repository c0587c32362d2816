"""The texture suite (seeded real bakes) and the VQ checks on it: fast VQ within 5% of the
exact PNN on small suite inputs, exact_ladder identical to vq(ratio=r), lazy PNN the same
merges as the eager update."""

import numpy as np
import pytest

from luxel.compress import suite, vq
from luxel.compress._pnn import pnn
from luxel.compress.quantization import exact_ladder

N_SMALL = 500


@pytest.fixture(scope="module")
def small():
    return {name: suite.textures(name, N_SMALL) for name in suite.SMALL}


def test_names_and_refusal():
    assert len(suite.names()) == len(suite.SCENES) * len(suite.MODELS) * len(suite.SAMPLES)
    with pytest.raises(ValueError, match="unknown suite input"):
        suite.textures("dense-xx-low", 10)


def test_seeded_bakes(small):
    t = suite.textures("gas-sun-low", 120)
    np.testing.assert_array_equal(t, suite.textures("gas-sun-low", 120))
    assert t.shape == (120, 16, 16) and t.dtype == np.float32
    for name, x in small.items():
        assert abs(len(x) - N_SMALL) < 0.3 * N_SMALL, name
        assert np.isfinite(x).all() and (x >= 0).all() and x.max() > 0, name
    # the inputs differ from one another (not one texture model renamed)
    means = sorted(float(x.mean()) for x in small.values())
    assert len(set(np.round(means, 3))) == len(means)


def test_cached(tmp_path):
    a = suite.cached("gaps-ao-low", 60, folder=tmp_path)
    assert len(list(tmp_path.glob("*.npy"))) == 1
    np.testing.assert_array_equal(a, suite.cached("gaps-ao-low", 60, folder=tmp_path))


def test_enlarge_all_distinct():
    t = suite.textures("twosize-di-low", 80)
    e = suite.enlarge(t, 1000, seed=3)
    assert e.shape == (1000, 16, 16) and (e >= 0).all()
    assert len(np.unique(e.reshape(1000, -1), axis=0)) == 1000
    np.testing.assert_array_equal(e, suite.enlarge(t, 1000, seed=3))


def test_fast_within_5pct_of_exact_on_suite(small):
    for name, t in small.items():
        for r, e in zip((2, 4, 16, 64), exact_ladder(t, (2, 4, 16, 64))):
            f = vq(t, ratio=r, method="fast", cell=128)  # several cells: boundaries matter
            assert f.size == e.size
            assert f.metrics.mse <= 1.05 * e.metrics.mse, (name, r,
                                                           f.metrics.mse / e.metrics.mse)


def test_exact_ladder_is_vq_exact(small):
    t = small["dense-di-low"]
    for r, lad in zip((3, 8, 40), exact_ladder(t, (3, 8, 40), codebook="uint8")):
        one = vq(t, ratio=r, codebook="uint8")
        np.testing.assert_array_equal(lad.index, one.index)
        np.testing.assert_array_equal(lad.codebook, one.codebook)
        assert lad.scale == one.scale


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lazy_same_merges_as_eager(seed):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(400, 12)) * np.linspace(3, 0.1, 12)
    w = rng.integers(1, 4, 400).astype(np.float64)
    m1, c1 = pnn(X.copy(), w.copy(), 7, lazy=True)
    m2, c2 = pnn(X.copy(), w.copy(), 7, lazy=False)
    np.testing.assert_array_equal(m1, m2)
    np.testing.assert_allclose(c1, c2, rtol=1e-12)


def test_molecular_crystal_packs_whole_molecules_without_clashes():
    """The suite's molecule input: whole 66-atom asymmetric units of 1YJP on its own cell,
    the second by the P 1 21 1 screw axis; atoms of different units no closer than a
    hydrogen bond (>= 2.4 A: the crystal's closest contacts are O...N/O bonds of ~2.5 A),
    bonded atoms of one unit overlapping deeply (vdW radii 1.5-1.8 A, bonds ~1.2-1.5 A)."""
    pytest.importorskip("MDAnalysis")
    from scipy.spatial import cKDTree

    f = suite.scene_frame("molecule", 3000)
    p = np.asarray(f.positions, np.float64)
    assert len(p) % 66 == 0 and 3000 <= len(p) < 3000 + 66
    unit = np.arange(len(p)) // 66
    pairs = cKDTree(p).query_pairs(2.4, output_type="ndarray")
    assert np.all(unit[pairs[:, 0]] == unit[pairs[:, 1]])
    assert len(pairs) > 50 * (len(p) // 66)  # bonded neighbours within each unit
    np.testing.assert_array_equal(p, suite.scene_frame("molecule", 3000).positions)
