"""VQ: exact vs the naive PNN on textures, fast vs exact distortion, zero codeword,
index dtype, nbytes, round trip, thread independence, max_distortion, distinct rows."""

import numpy as np
import pytest

from luxel.compress import VQ, CompressError, synthetic, vq
from luxel.compress import quantization
from luxel.compress._rows import first_of_equal, row_hashes
from luxel.config import threads

from .test_compress_pnn import naive_pnn, sse


@pytest.fixture(scope="module")
def tex3k():
    return synthetic.textures(3000, seed=11)


def test_exact_matches_naive_distortion():
    t = synthetic.textures(150, res=4, seed=3, group=3)
    flat = t.reshape(len(t), -1).astype(np.float64)
    nz = flat.any(1)
    r = vq(t, size=31)
    assert r.size == 31 and r.zero_code
    _, costs = naive_pnn(flat[nz], 30)
    got = ((r.decode().reshape(len(t), -1) - flat) ** 2).sum()
    np.testing.assert_allclose(got, costs.sum(), rtol=1e-6)  # float32 codebook rounding
    np.testing.assert_allclose(sse(flat[nz], r.index[nz]), costs.sum(), rtol=1e-9)


def test_zero_codeword_exact_on_black(tex3k):
    r = vq(tex3k, ratio=16)
    black = ~tex3k.reshape(len(tex3k), -1).any(1)
    assert black.any()
    assert np.all(r.codebook[0] == 0) and np.all(r.index[black] == 0)
    assert np.all(r.index[~black] > 0)
    assert np.all(r.decode()[black] == 0)


def test_fast_close_to_exact(tex3k):
    # measured: 1.0048 (4:1), 1.0047 (16:1), 1.0015 (64:1) with 6 equal cells of <= 512
    for ratio in (4, 16, 64):
        e = vq(tex3k, ratio=ratio)
        f = vq(tex3k, ratio=ratio, method="fast", cell=512)  # 6 cells: boundaries matter
        assert f.size == e.size
        assert f.metrics.mse <= 1.05 * e.metrics.mse, (ratio, f.metrics.mse / e.metrics.mse)


def test_fast_independent_of_threads(tex3k):
    with threads(1):
        a = vq(tex3k, ratio=4, method="fast", cell=256)
    with threads(2):
        b = vq(tex3k, ratio=4, method="fast", cell=256)
    np.testing.assert_array_equal(a.index, b.index)
    np.testing.assert_array_equal(a.codebook, b.codebook)


def test_shapes_dtypes_nbytes_roundtrip(tex3k):
    r = vq(tex3k, size=300)
    d = r.decode()
    assert d.shape == tex3k.shape and d.dtype == np.float32
    assert r.index.dtype == np.uint16 and r.codebook.dtype == np.float32
    assert r.nbytes == 300 * 256 * 4 + 3000 * 2
    m = r.metrics
    assert m.bytes_per_particle == r.nbytes / 3000
    assert m.ratio == pytest.approx(3000 * 256 / r.nbytes)
    diff = d.astype(np.float64) - tex3k
    assert m.mse == pytest.approx((diff ** 2).mean(), rel=1e-9)
    assert m.max_abs_error == pytest.approx(np.abs(diff).max())
    assert m.psnr == pytest.approx(10 * np.log10(1 / m.mse))
    r2 = VQ.from_arrays(r.to_arrays())
    np.testing.assert_array_equal(r2.decode(), d)
    assert r.params["size"] == 300


def test_max_distortion(tex3k):
    r = vq(tex3k, max_distortion=2e-3)
    assert r.metrics.mse <= 2e-3 * (1 + 1e-6)
    assert 1 < r.size < 3000
    rf = vq(tex3k, max_distortion=2e-3, method="fast", cell=512)
    assert rf.metrics.mse <= 2e-3 * (1 + 1e-6)
    assert vq(tex3k, size=1000, max_distortion=2e-3).size == 1000  # size first
    assert vq(tex3k, size=50, max_distortion=2e-3).size == r.size  # distortion first


def test_duplicates_and_ratio_one():
    t = synthetic.textures(40, seed=2)
    t = np.concatenate([t, t[:10]])  # exact duplicates
    distinct = len(np.unique(t.reshape(len(t), -1), axis=0))
    r = vq(t, size=distinct)
    assert r.metrics.mse == 0.0 and r.metrics.max_abs_error == 0.0


def test_uint8_codebook(tex3k):
    f = vq(tex3k, size=300)
    q = vq(tex3k, size=300, codebook="uint8")
    assert q.codebook.dtype == np.uint8 and q.nbytes == 300 * 256 + 3000 * 2 + 4
    np.testing.assert_array_equal(q.index, f.index)
    # rounding to the 8-bit grid moves a codeword texel by at most half a level
    assert np.abs(q.codebook_f32() - f.codebook).max() <= 0.5 / 255 + 1e-7
    np.testing.assert_array_equal(VQ.from_arrays(q.to_arrays()).decode(), q.decode())
    exact = vq(tex3k[:40], size=len(np.unique(tex3k[:40].reshape(40, -1), axis=0)),
               codebook="uint8")
    assert exact.metrics.max_abs_error < 1e-6  # inputs on the k/255 grid stay exact


def test_distinct_rows_by_hash():
    rng = np.random.default_rng(12)
    base = rng.random((50, 16)).astype(np.float32)
    flat = base[rng.integers(0, 50, 400)]
    flat[::9] = 0.0  # black rows
    flat[5] = -0.0  # all texels -0.0: black too (no texel is non-zero)
    zero, nz, any_zero, u, inv, cnt = quantization._distinct(flat)
    assert any_zero and zero[5] and np.array_equal(zero, ~flat.any(1))
    ref, ref_cnt = np.unique(flat[nz], axis=0, return_counts=True)
    assert len(u) == len(ref) and sorted(cnt) == sorted(ref_cnt)
    np.testing.assert_array_equal(u[inv], flat[nz])  # every row maps to its own value
    first = [int(np.flatnonzero(inv == k)[0]) for k in range(len(u))]
    assert first == sorted(first)  # distinct rows in the order of first occurrence
    # hash collisions are split by the bitwise check: all hashes equal
    bits = flat.view(np.uint32)
    rep = first_of_equal(bits, nz, np.arange(len(nz)), np.zeros(len(nz), np.uint64))
    np.testing.assert_array_equal(rep, np.array(first)[inv])
    h = row_hashes(bits, nz)
    assert len(np.unique(h)) == len(u)  # equal rows, equal hashes; no collision here


def test_cell_bounds(tex3k):
    # a cell's distance matrix is cell^2 / 2 float64 per thread: the size is bounded
    for bad in (1, 16385, 2.5):
        with pytest.raises(CompressError, match="cell must be an integer in"):
            vq(tex3k[:50], ratio=4, method="fast", cell=bad)


@pytest.mark.parametrize("N,cell", [(1000, 128), (4097, 4096), (12345, 1000), (300, 300)])
def test_partition_equal_cells(N, cell):
    # ceil(N / cell) cells of equal size (to one row) whatever N, every row in one cell
    from luxel.compress._cells import partition
    P = np.random.default_rng(N).normal(size=(N, 5)) * np.array([5, 3, 1, 0.5, 0.1])
    cells = partition(P, cell)
    sizes = [len(c) for c in cells]
    assert len(cells) == -(-N // cell)
    assert max(sizes) <= cell and max(sizes) - min(sizes) <= 1
    np.testing.assert_array_equal(np.sort(np.concatenate(cells)), np.arange(N))
