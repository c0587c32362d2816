"""luxel.rendering.comparison: RMSE / PSNR / SSIM over the foreground, masks, the error image."""

import math

import numpy as np
import pytest
from skimage.metrics import structural_similarity

from luxel.errors import RenderError
from luxel.rendering.colors import linear_to_srgb, srgb_to_linear
from luxel.rendering.comparison import diff


def _image(h=40, w=48, seed=0):
    """A smooth foreground disc on the white background."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w]
    img = np.ones((h, w, 3), np.float32)
    disc = (yy - h / 2) ** 2 + (xx - w / 2) ** 2 < (0.4 * h) ** 2
    shade = 0.2 + 0.6 * (xx / w)[..., None] * np.array([1.0, 0.8, 0.6])
    img[disc] = (shade + 0.02 * rng.standard_normal((h, w, 3)))[disc]
    return img, disc


def test_identical_images():
    a, disc = _image()
    r = diff(a, a.copy())
    assert r.rmse == 0.0 and r.psnr == math.inf and r.max_abs_error == 0.0
    assert r.ssim == pytest.approx(1.0, abs=1e-12)
    assert r.n_foreground == disc.sum() and r.n_pixels == a.shape[0] * a.shape[1]
    np.testing.assert_array_equal(r.mask, disc)
    assert not r.error.any()


def test_known_offset_gives_exact_rmse_and_psnr():
    a, disc = _image()
    delta = 0.01
    sign = np.where((np.indices(a.shape[:2]).sum(0) % 2) == 0, 1.0, -1.0)[..., None]
    b = a.astype(np.float64)
    b[disc] += delta * np.broadcast_to(sign, a.shape)[disc]
    r = diff(a, b)
    assert r.rmse == pytest.approx(delta, rel=1e-5)
    assert r.psnr == pytest.approx(40.0, abs=1e-3)
    assert r.max_abs_error == pytest.approx(delta, rel=1e-5)
    assert r.ssim < 1.0


def test_gaussian_noise_rmse_is_sigma():
    h, w, sigma = 200, 200, 0.05
    a = np.full((h, w, 3), 0.5)
    noise = np.random.default_rng(1).normal(0, sigma, a.shape)
    r = diff(a, a + noise, np.ones((h, w), bool))
    # RMSE of n = 120000 normal samples: relative standard error 1/sqrt(2n) = 0.2 %.
    assert r.rmse == pytest.approx(sigma, rel=0.01)
    assert r.psnr == pytest.approx(20 * math.log10(1 / sigma), abs=0.1)


def test_ssim_equals_scikit_image_on_the_whole_image_in_srgb():
    a, _ = _image(seed=2)
    b, _ = _image(seed=3)
    r = diff(a, b, np.ones(a.shape[:2], bool))
    ref = structural_similarity(linear_to_srgb(a), linear_to_srgb(b), channel_axis=2,
                                data_range=1.0, gaussian_weights=True, sigma=1.5,
                                use_sample_covariance=False)
    assert r.ssim == pytest.approx(ref, abs=1e-12)
    assert 0.0 < r.ssim < 1.0


def test_values_are_clipped_to_peak():
    a, disc = _image()
    b = a.copy()
    a[disc] = 3.0
    b[disc] = 1.5  # both above the peak: the same displayed image
    r = diff(a, b)
    assert r.rmse == 0.0 and r.psnr == math.inf
    r2 = diff(a, b, peak=4.0)
    assert r2.rmse == pytest.approx(1.5) and r2.psnr == pytest.approx(20 * math.log10(4 / 1.5))


def test_foreground_from_a_b_both_and_hits():
    h, w = 20, 20
    a = np.ones((h, w, 3))
    b = np.ones((h, w, 3))
    a[2:8, 2:8] = 0.3    # only in A
    b[10:18, 10:18] = 0.3  # only in B
    assert diff(a, b, mask_from="A").n_foreground == 36
    assert diff(a, b, mask_from="B").n_foreground == 64
    r = diff(a, b)
    assert r.n_foreground == 100
    # every foreground pixel differs by 0.7 in all channels
    assert r.rmse == pytest.approx(0.7)
    hits = np.full((h, w), -1, np.int32)
    hits[0, :5] = 3
    assert diff(a, b, hits).n_foreground == 5
    hits_b = np.full((h, w), -1, np.int32)
    hits_b[19, :7] = 0
    assert diff(a, b, (hits, hits_b)).n_foreground == 12
    # another background colour
    bg = (0.0, 0.0, 0.0)
    with pytest.raises(RenderError, match="no foreground"):
        diff(np.zeros((h, w, 3)), a, background=bg, mask_from="A")
    assert diff(np.zeros((h, w, 3)), a, background=bg, mask_from="B").n_foreground == h * w


@pytest.mark.parametrize("a, b, kw, msg", [
    (np.ones((10, 10, 3)), np.ones((10, 12, 3)), {}, "differ in shape"),
    (np.ones((10, 10, 3)), np.ones((10, 10, 3)), {}, "no foreground"),
    (np.zeros((9, 30, 3)), np.zeros((9, 30, 3)), {}, "at least 11x11"),
    (np.zeros((10, 10, 3)), np.zeros((10, 10, 3)), {"mask": np.ones((3, 3), bool)}, "shape"),
    (np.full((10, 10, 3), np.nan), np.zeros((10, 10, 3)), {}, "NaN"),
    (np.zeros((10, 10, 2)), np.zeros((10, 10, 2)), {}, "(H, W, 3)"),
    (np.zeros((10, 10, 3)), np.zeros((10, 10, 3)), {"mask_from": "C"}, "mask_from"),
])
def test_errors(a, b, kw, msg):
    with pytest.raises(RenderError, match=msg.replace("(", r"\(").replace(")", r"\)")):
        diff(a, b, **kw)


def test_error_image_scale_and_colours():
    import matplotlib

    a, disc = _image()
    b = a.copy()
    b[disc] += 0.05
    b[20, 24] += 0.1  # the largest error: the top of the colormap
    r = diff(a, b)
    img, vmax = r.error_image()
    assert vmax == pytest.approx(r.error.max()) and vmax == pytest.approx(0.15, rel=1e-4)
    assert img.shape == a.shape and img.dtype == np.float32
    top = matplotlib.colormaps["magma"](1.0)[:3]
    np.testing.assert_allclose(linear_to_srgb(img[20, 24]), top, atol=1e-6)
    np.testing.assert_allclose(img[0, 0], 0.5)  # background: neutral grey
    mid = matplotlib.colormaps["magma"](0.05 / 0.15)[:3]
    y, x = np.argwhere(disc & (np.abs(r.error - 0.05) < 1e-6))[0]
    np.testing.assert_allclose(linear_to_srgb(img[y, x]), mid, atol=1e-2)
    # a fixed scale clips: errors above it get the top colour
    img2, v2 = r.error_image(vmax=0.05)
    assert v2 == 0.05
    np.testing.assert_allclose(linear_to_srgb(img2[20, 24]), top, atol=1e-6)
    # identical images: finite scale, the bottom colour
    img3, v3 = diff(a, a).error_image()
    assert v3 > 0
    np.testing.assert_allclose(img3[disc][0], srgb_to_linear(matplotlib.colormaps["magma"](0.0)[:3]),
                               atol=1e-6)
    with pytest.raises(RenderError, match="colormap"):
        r.error_image(cmap="no-such-map")
