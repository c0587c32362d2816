"""Cull round trip and the errors of bad input for every compressor."""

import numpy as np
import pytest

from luxel.compress import CompressError, Culled, cull, pca, synthetic, vq
from luxel.errors import LuxelError


def test_cull_roundtrip():
    t = synthetic.textures(1000, seed=1, zero_fraction=0.3)
    c = cull(t)
    black = ~t.reshape(1000, -1).any(1)
    np.testing.assert_array_equal(c.kept, np.flatnonzero(~black))
    assert c.kept.dtype == np.int64
    assert c.fraction_removed == pytest.approx(black.mean())
    np.testing.assert_array_equal(c.decode(), t)
    assert c.metrics.mse == 0 and c.metrics.psnr == np.inf
    assert c.nbytes == (~black).sum() * 256 * 4 + 125
    c2 = Culled.from_arrays(c.to_arrays())
    np.testing.assert_array_equal(c2.decode(), t)


def test_cull_all_black_is_allowed():
    c = cull(np.zeros((5, 4, 4), np.float32))
    assert c.fraction_removed == 1.0 and c.decode().shape == (5, 4, 4)


def test_error_is_luxel_and_value_error():
    assert issubclass(CompressError, LuxelError) and issubclass(CompressError, ValueError)


good = synthetic.textures(50, seed=0)
nan = good.copy()
nan[3, 2, 2] = np.nan


@pytest.mark.parametrize("fn", [cull, lambda t: vq(t, size=4), lambda t: pca(t, k=2)])
@pytest.mark.parametrize("bad", [np.zeros((0, 16, 16), np.float32), np.zeros((4, 16, 8)),
                                 np.zeros((4, 16)), nan, (good * 255).astype(np.uint8)])
def test_bad_textures(fn, bad):
    with pytest.raises(CompressError):
        fn(bad)


@pytest.mark.parametrize("kw", [dict(size=51), dict(size=0), dict(ratio=0.5),
                                dict(size=4, ratio=4), dict(), dict(size=4, method="x"),
                                dict(size=1), dict(max_distortion=-1.0), dict(size=2.5)])
def test_bad_vq_options(kw):
    with pytest.raises(CompressError):
        vq(good, **kw)


def test_vq_more_codewords_than_distinct():
    t = np.repeat(good[:5], 4, axis=0)  # 20 textures, at most 5 distinct
    distinct = len(np.unique(t.reshape(20, -1), axis=0))
    vq(t, size=distinct)
    with pytest.raises(CompressError, match="distinct"):
        vq(t, size=distinct + 1)


@pytest.mark.parametrize("kw", [dict(k=0), dict(k=257), dict(k=3.0), dict(coefficients="int4")])
def test_bad_pca_options(kw):
    with pytest.raises(CompressError):
        pca(good, **kw)


def test_all_black_rejected_by_vq_and_pca():
    z = np.zeros((10, 16, 16), np.float32)
    with pytest.raises(CompressError, match="black"):
        vq(z, size=2)
    with pytest.raises(CompressError, match="black"):
        pca(z, k=2)
    with pytest.raises(CompressError):  # fewer non-zero textures than k
        pca(np.concatenate([z, good[:3]]), k=5)


def test_vq_ratio_beyond_the_distinct_textures_names_the_ratio_that_works():
    # Mostly-black bakes have few distinct textures: the error says which ratio would do,
    # and that ratio does.
    t = np.zeros((20, 4, 4), np.float32)
    t[:5] = np.random.default_rng(0).random((5, 4, 4)) + 0.1
    with pytest.raises(CompressError, match=r"distinct textures 6: ask for size <= 6 or a "
                                            r"ratio >= 3.4"):
        vq(t, ratio=2)
    assert vq(t, ratio=3.4).size == 6
