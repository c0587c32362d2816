"""Comparing two rendered images: RMSE, PSNR and SSIM over the foreground, and a
false-colour error image.

Definitions (all on linear RGB images (H, W, 3), as ``render`` returns and ``--npy`` writes):

* Values are first clipped to ``[0, peak]`` (``peak`` = 1 by default: the range an image
  shows at exposure 1, before the sRGB encoding of the PNG). Clipping keeps one
  over-exposed highlight from dominating the metrics and makes PSNR's peak meaningful.
* **RMSE** = sqrt(mean over foreground pixels and the 3 channels of (a - b)^2), linear units.
* **PSNR** = 20 log10(peak / RMSE) dB, infinite for identical images.
* **SSIM** (Wang et al. 2004, scikit-image's ``structural_similarity`` with the paper's
  Gaussian window, sigma 1.5, ``data_range`` = 1) on the **sRGB-encoded** clipped images —
  SSIM models the perceived structure of a *displayed* image, so it gets display values —
  computed per channel, then averaged over the foreground pixels of its per-pixel map that
  lie at least 5 pixels inside the image (as scikit-image's own mean; images must be at
  least 11 x 11). Windows near the silhouette include background pixels, as for any
  masked SSIM.
* **Foreground**: pixels that are not exactly the background colour in A or in B
  (``mask_from="both"``, the default), or in A only / B only; or an explicit boolean mask
  (H, W); or hits arrays (H, W) int (-1 = background, as ``render(..., return_hits=True)``
  returns), one or a pair (then their union).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..errors import RenderError

__all__ = ["DiffResult", "diff", "foreground_mask"]

#: Side of scikit-image's Gaussian SSIM window for sigma = 1.5: 2 * int(3.5 * 1.5 + 0.5) + 1.
_SSIM_WIN = 11


@dataclass(frozen=True)
class DiffResult:
    """The comparison of two images (see the module docstring for the definitions).

    Attributes
    ----------
    rmse : float, linear units (of values clipped to [0, peak])
    psnr : float, dB (inf when the foreground is identical)
    ssim : float in [-1, 1] (1: identical)
    max_abs_error : float, largest |a - b| over foreground pixels and channels
    n_foreground, n_pixels : int
    peak : float
    error : (H, W) float64 per-pixel error, the root-mean-square over the 3 channels
        of a - b (clipped values); 0 outside the foreground
    mask : (H, W) bool foreground
    """

    rmse: float
    psnr: float
    ssim: float
    max_abs_error: float
    n_foreground: int
    n_pixels: int
    peak: float
    error: np.ndarray
    mask: np.ndarray

    def as_dict(self) -> dict:
        """The scalar metrics as a JSON-able dict (inf PSNR as the float inf)."""
        return {"rmse": self.rmse, "psnr": self.psnr, "ssim": self.ssim,
                "max_abs_error": self.max_abs_error, "n_foreground": self.n_foreground,
                "n_pixels": self.n_pixels, "peak": self.peak}

    def error_image(self, vmax: float | None = None, cmap: str = "magma",
                    background: npt.ArrayLike = (0.5, 0.5, 0.5)) -> tuple[np.ndarray, float]:
        """False-colour picture of :attr:`error`: ``cmap`` over [0, ``vmax``] on the
        foreground, ``background`` (linear RGB) elsewhere.

        ``vmax`` defaults to the largest per-pixel error (or 1e-12 for identical images, so
        the scale stays finite). Returns ``(image, vmax)``: image (H, W, 3) float32 *linear*
        RGB, such that :func:`luxel.rendering.write_png` writes the colormap's own sRGB colours.
        """
        import matplotlib

        from .colors import srgb_to_linear

        top = float(self.error[self.mask].max()) if self.n_foreground else 0.0
        vmax = float(vmax) if vmax is not None else max(top, 1e-12)
        if not (math.isfinite(vmax) and vmax > 0):
            raise RenderError(f"the error scale must be positive, got {vmax}")
        try:
            cm = matplotlib.colormaps[cmap]
        except KeyError:
            raise RenderError(f"unknown colormap {cmap!r}") from None
        srgb = cm(np.clip(self.error / vmax, 0.0, 1.0))[..., :3]
        img = srgb_to_linear(srgb).astype(np.float32)
        bg = np.asarray(background, np.float32)
        img[~self.mask] = bg
        return img, vmax

    def summary(self) -> str:
        """One line: RMSE, PSNR, SSIM, max error and the foreground size."""
        psnr = "inf" if math.isinf(self.psnr) else f"{self.psnr:.2f}"
        return (f"rmse {self.rmse:.6g}  psnr {psnr} dB  ssim {self.ssim:.4f}  "
                f"max {self.max_abs_error:.4g}  foreground {self.n_foreground} of "
                f"{self.n_pixels} pixels")


def _as_image(x: npt.ArrayLike, name: str) -> np.ndarray:
    a = np.asarray(x)
    if a.ndim == 2:
        a = np.repeat(a[:, :, None], 3, axis=2)
    if a.ndim != 3 or a.shape[2] not in (3, 4) or not np.issubdtype(a.dtype, np.number):
        raise RenderError(f"{name} must be an (H, W, 3) image, got shape {a.shape} {a.dtype}")
    a = a[..., :3].astype(np.float64)
    if not np.isfinite(a).all():
        raise RenderError(f"{name} has NaN or infinite values")
    return a


def foreground_mask(a: np.ndarray, b: np.ndarray, mask: object = None,
                    background: npt.ArrayLike = (1.0, 1.0, 1.0),
                    mask_from: str = "both") -> np.ndarray:
    """(H, W) bool foreground of images a and b (H, W, 3); see the module docstring."""
    h, w = a.shape[:2]
    if mask is None:
        bg = np.asarray(background, np.float64).reshape(-1)
        if bg.shape != (3,):
            raise RenderError(f"background must be 3 numbers, got {background!r}")
        fa = np.any(a != bg, axis=2)
        fb = np.any(b != bg, axis=2)
        try:
            return {"both": fa | fb, "a": fa, "b": fb}[mask_from.lower()]
        except KeyError:
            raise RenderError(f"mask_from must be 'A', 'B' or 'both', got {mask_from!r}") from None
    parts = list(mask) if isinstance(mask, (tuple, list)) else [mask]
    out = np.zeros((h, w), bool)
    for m in parts:
        m = np.asarray(m)
        if m.shape != (h, w):
            raise RenderError(f"the mask must have the images' shape {(h, w)}, got {m.shape}")
        out |= m if m.dtype == bool else (m >= 0)
    return out


def diff(a: npt.ArrayLike, b: npt.ArrayLike, mask: object = None, *,
         background: npt.ArrayLike = (1.0, 1.0, 1.0), mask_from: str = "both",
         peak: float = 1.0) -> DiffResult:
    """Compare two linear RGB images over their foreground.

    Parameters
    ----------
    a, b : (H, W, 3) (or (H, W) grey) linear images of the same shape
    mask : None (foreground from the background colour), an (H, W) bool array, or an
        (H, W) int hits array (>= 0: foreground), or a pair of them (their union)
    background : the background colour, linear RGB (default white, as ``render``'s)
    mask_from : "both" (foreground in A or in B), "A" or "B" — with ``mask=None``
    peak : values are clipped to [0, peak]; PSNR's peak

    Returns
    -------
    DiffResult — RMSE, PSNR, SSIM, max error, the per-pixel error map and the mask
    """
    try:
        from skimage.metrics import structural_similarity
    except ImportError:
        raise RenderError("SSIM needs the optional package scikit-image; install it with: "
                          "pip install 'luxel[diff]'") from None

    from .colors import linear_to_srgb

    A, B = _as_image(a, "image A"), _as_image(b, "image B")
    if A.shape != B.shape:
        raise RenderError(f"the images differ in shape: {A.shape[:2]} and {B.shape[:2]}")
    peak = float(peak)
    if not (math.isfinite(peak) and peak > 0):
        raise RenderError(f"peak must be positive, got {peak}")
    m = foreground_mask(A, B, mask, background, mask_from)
    n = int(m.sum())
    ca, cb = np.clip(A, 0.0, peak), np.clip(B, 0.0, peak)
    d = ca - cb
    err = np.sqrt(np.mean(d * d, axis=2))
    err[~m] = 0.0
    if n == 0:
        raise RenderError("no foreground pixel to compare (every pixel is the background "
                          "colour, or the mask is empty)")
    mse = float(np.mean(d[m] ** 2))
    rmse = math.sqrt(mse)
    psnr = math.inf if mse == 0 else 20.0 * math.log10(peak / rmse)
    h, w = A.shape[:2]
    if min(h, w) < _SSIM_WIN:
        raise RenderError(f"SSIM needs images of at least {_SSIM_WIN}x{_SSIM_WIN} pixels, "
                          f"got {w}x{h}")
    sa, sb = linear_to_srgb(ca / peak), linear_to_srgb(cb / peak)
    _, smap = structural_similarity(sa, sb, channel_axis=2, data_range=1.0, full=True,
                                    gaussian_weights=True, sigma=1.5,
                                    use_sample_covariance=False)
    # Like scikit-image's own mean, leave out the border where the window hangs off the
    # image (its values there come from reflected padding), unless that leaves nothing.
    pad = (_SSIM_WIN - 1) // 2
    inner = np.zeros_like(m)
    inner[pad:h - pad, pad:w - pad] = True
    sm = m & inner if (m & inner).any() else m
    ssim = float(np.mean(smap[sm]))
    return DiffResult(rmse=rmse, psnr=psnr, ssim=ssim, max_abs_error=float(np.abs(d[m]).max()),
                      n_foreground=n, n_pixels=h * w, peak=peak, error=err, mask=m)
