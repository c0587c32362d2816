"""PCA against numpy SVD, discarded-eigenvalue error, streaming, uint8 bound, accounting."""

import numpy as np
import pytest

from luxel.compress import PCA, pca, synthetic
from luxel.compress.principal import moments


@pytest.fixture(scope="module")
def tex():
    return synthetic.textures(4000, seed=21)


def test_basis_spans_svd_subspace(tex):
    flat = tex.reshape(len(tex), -1).astype(np.float64)
    x = flat[flat.any(1)]
    xc = x - x.mean(0)
    _, s, vt = np.linalg.svd(xc, full_matrices=False)
    for k in (4, 8, 16):
        r = pca(tex, k=k)
        E = r.basis.reshape(k, -1).astype(np.float64)
        np.testing.assert_allclose(E @ E.T, np.eye(k), atol=1e-5)
        np.testing.assert_allclose(E.T @ E, vt[:k].T @ vt[:k], atol=1e-4)
        # error of the unquantised projection = discarded eigenvalues / D per texel
        rec = (xc @ E.T) @ E
        mse = ((xc - rec) ** 2).sum() / len(x)
        lam = s ** 2 / len(x)
        np.testing.assert_allclose(mse, lam[k:].sum(), rtol=1e-4)
        np.testing.assert_allclose(r.eigenvalues[:k], lam[:k], rtol=1e-6)
        # the stored float16 representation adds little on top
        tot = lam[k:].sum() * len(x) / (len(tex) * 256)
        assert tot <= r.metrics.mse <= 1.01 * tot


def test_streaming_equals_one_shot(tex):
    flat = tex.reshape(len(tex), -1)
    m1, c1, n1 = moments(flat, chunk=97)
    m2, c2, n2 = moments(flat, chunk=10**6)
    assert n1 == n2 == len(tex)
    np.testing.assert_allclose(m1, m2, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(c1, c2, rtol=1e-10, atol=1e-14)
    a, b = pca(tex, k=8, chunk=97), pca(tex, k=8)
    np.testing.assert_allclose(np.abs(np.einsum("kd,kd->k", a.basis.reshape(8, -1),
                                                b.basis.reshape(8, -1))), 1, atol=1e-5)
    np.testing.assert_allclose(a.decode(), b.decode(), atol=1e-3)


def test_uint8_coefficient_bound(tex):
    r8 = pca(tex, k=8, coefficients="uint8")
    assert r8.coefficients.dtype == np.uint8
    flat = tex.reshape(len(tex), -1)
    x = flat[r8.mask]
    E = r8.basis.reshape(8, -1)
    exact = (x - r8.mean.reshape(-1)) @ E.T @ E + r8.mean.reshape(-1)
    bound = np.abs(E).T @ ((r8.hi - r8.lo) / 510)  # (D,) per texel
    err = np.abs(r8.decode().reshape(len(tex), -1)[r8.mask] - exact)
    assert np.all(err <= bound + 1e-5)


def test_decode_accounting_roundtrip(tex):
    for c in ("float16", "uint8"):
        r = pca(tex, k=6, coefficients=c)
        d = r.decode()
        assert d.shape == tex.shape and d.dtype == np.float32
        black = ~r.mask
        assert black.any() and np.all(d[black] == 0)
        M = int(r.mask.sum())
        per = 2 if c == "float16" else 1
        extra = 0 if c == "float16" else 2 * 6 * 4
        assert r.nbytes == 256 * 4 + 6 * 256 * 4 + M * 6 * per + extra + (4000 + 7) // 8
        r2 = PCA.from_arrays(r.to_arrays())
        np.testing.assert_array_equal(r2.decode(), d)
        assert r.params["k"] == 6
    nz = tex[tex.reshape(len(tex), -1).any(1)]
    assert pca(nz, k=4).nbytes == 256 * 4 * 5 + len(nz) * 4 * 2  # no mask when none culled
