"""``shading="reference-ao"`` / ``"reference-di"``: per-pixel Monte Carlo, progressive.

The same lighting model as the bake (``AmbientOcclusion`` / ``DiffuseInterreflection``)
evaluated at each pixel's visible point instead of in textures, so ``plt`` images can be
checked against it: with enough samples, a pixel of ``reference-di`` is colour x T(point),
and a ``plt`` pixel is colour x (T bilinearly interpolated from the texels), which differs
only by the texture's resolution and noise. Samples are added in passes; a time budget
stops after the pass that reaches it.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable

import numpy as np

from .._sampling import sobol_table
from ..baking.models import AmbientOcclusion, DiffuseInterreflection
from ..errors import RenderError
from ._reference import MODEL_AO, MODEL_DI, reference_kernel

#: Samples per pixel when none are given.
DEFAULT_SAMPLES = 64
#: Most samples per pixel (the Sobol' table is built for the whole count).
MAX_SAMPLES = 1 << 16

def reference_T(acc, raster: np.ndarray, hits: np.ndarray, depth: np.ndarray, bands: np.ndarray,
                band: int, model: AmbientOcclusion | DiffuseInterreflection,
                samples: int | None = None, seed: int = 0, time_budget: float | None = None,
                progress: bool | Callable[[int, int], None] | None = None,
                pass_samples: int | None = None) -> tuple[np.ndarray, int]:
    """Monte Carlo estimate of T at the visible point of every pixel.

    Parameters
    ----------
    acc, raster, hits, depth, bands, band : the visibility pass and its band layout
    model : AmbientOcclusion or DiffuseInterreflection (as in the bake)
    samples : samples per pixel (default :data:`DEFAULT_SAMPLES`)
    seed : key of the random numbers
    time_budget : seconds; stop after the pass that exceeds it (None: all samples)
    progress : True for a progress bar on stderr, or a callable(done, total) after each pass
    pass_samples : samples per pass (default: about 2 s of work per pass, at least 1)

    Returns
    -------
    (T, done): T (H, W) float64 (0 on the background), done = samples per pixel used
    """
    s_total = int(samples if samples is not None else DEFAULT_SAMPLES)
    if not 1 <= s_total <= MAX_SAMPLES:
        raise RenderError(f"samples must be in 1..{MAX_SAMPLES}, got {samples}")
    if time_budget is not None and not (math.isfinite(time_budget) and time_budget > 0):
        raise RenderError(f"time_budget must be a positive number of seconds, got {time_budget}")
    m_bits = max(1, math.ceil(math.log2(s_total)))
    table = sobol_table(1 << m_bits)
    if isinstance(model, AmbientOcclusion):
        kind, bounces, albedo, sky_term, sun, sun_term = MODEL_AO, 0, 0.0, 1.0, (0, 0, 1), 0.0
        md = math.inf if model.max_distance is None else float(model.max_distance)
    else:
        kind, bounces, albedo = MODEL_DI, int(model.bounces), float(model.albedo)
        sky_term = model.sky / model.l_ref
        sun = model.sun.direction if model.sun else (0.0, 0.0, 1.0)
        sun_term = model.sun.irradiance / (math.pi * model.l_ref) if model.sun else 0.0
        md = math.inf
    sun = np.asarray(sun, np.float64)
    accum = np.zeros(hits.shape, np.float64)
    bar = None
    if progress is True:
        from tqdm import tqdm

        bar = tqdm(total=s_total, unit="spp", desc=f"reference {'ao' if kind == MODEL_AO else 'di'}",
                   file=sys.stderr, dynamic_ncols=True)
    cb = progress if callable(progress) else None
    t0 = time.perf_counter()
    done = 0
    step = int(pass_samples) if pass_samples else 1
    try:
        while done < s_total:
            n = min(step, s_total - done)
            ts = time.perf_counter()
            reference_kernel(acc, raster, hits, depth, done, done + n, m_bits, table, int(seed),
                             kind, bounces, albedo, sky_term, sun, sun_term, md, bands, band,
                             accum)
            done += n
            if bar is not None:
                bar.update(n)
            if cb is not None:
                cb(done, s_total)
            if time_budget is not None and time.perf_counter() - t0 >= time_budget:
                break
            if not pass_samples:
                # Aim at ~2 s per pass: progress and the budget stay responsive.
                per = (time.perf_counter() - ts) / n
                step = max(1, min(s_total, int(2.0 / max(per, 1e-9))))
    finally:
        if bar is not None:
            bar.close()
    return accum / done, done
