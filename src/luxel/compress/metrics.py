"""Honest error and size metrics of a compressed representation against its input."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class Metrics:
    """Size and error of one representation, measured against the input T values.

    ``ratio`` compares with the raw store layout, one uint8 per texel (256 B per particle
    at 16x16). ``psnr`` uses peak 1.0 (T = 1 is 255 in 8-bit storage), in dB; infinite
    for an exact representation. Errors are per texel over all N particles (culled ones
    included, where every representation is exact).
    """

    n: int                    #: particles
    bytes_per_particle: float  #: nbytes / n
    ratio: float              #: raw uint8 bytes / nbytes
    mse: float                #: mean squared texel error
    psnr: float               #: 10 log10(1 / mse) dB
    max_abs_error: float      #: largest |decoded - input| over all texels
    encode_s: float           #: wall seconds of the encoder
    decode_s: float           #: wall seconds of one decode()

    def as_dict(self) -> dict[str, float]:
        """The fields as a plain dict (JSON-friendly)."""
        return asdict(self)


def error_stats(original: np.ndarray, decoded: np.ndarray,
                chunk: int = 65536) -> tuple[float, float]:
    """(mse, max_abs_error) of ``decoded`` against ``original`` (both (N, ...)), in float64,
    chunked so that no full-size float64 temporary is made."""
    n = len(original)
    a = original.reshape(n, -1)
    b = decoded.reshape(n, -1)
    sse = 0.0
    mx = 0.0
    for s in range(0, n, chunk):
        d = a[s:s + chunk].astype(np.float64) - b[s:s + chunk]
        sse += float(np.einsum("ij,ij->", d, d))
        if d.size:
            mx = max(mx, float(np.abs(d).max()))
    return sse / max(a.size, 1), mx


def measure(rep, original: np.ndarray, encode_s: float) -> Metrics:
    """Decode ``rep`` once (timed) and compare it with ``original`` (N, res, res) float32."""
    import time

    t = time.perf_counter()
    dec = rep.decode()
    decode_s = time.perf_counter() - t
    mse, mx = error_stats(original, dec)
    n = len(original)
    raw = original[0].size * n  # uint8 per texel
    nb = rep.nbytes
    psnr = math.inf if mse == 0.0 else 10.0 * math.log10(1.0 / mse)
    return Metrics(n=n, bytes_per_particle=nb / n, ratio=raw / nb, mse=mse, psnr=psnr,
                   max_abs_error=mx, encode_s=encode_s, decode_s=decode_s)
