"""Texel-space shrinkage of a baked texture (the recipe's ``denoise``, issue 17).

A texel's plain mean of S samples is noisy; its 3x3 neighbourhood mostly is not far from it.
The shrinkage moves each texel towards a 1-2-1 blur of its neighbourhood only as far as
sample noise can explain the difference between them:

    b   = (1-2-1 x 1-2-1 weighted mean of the texel and its 8 neighbours; phi wraps, theta
           clamps at the poles: the row beyond a pole is the pole row itself)
    s^2 = kappa * b' (scale - b') / S,   b' = b clamped to [0, scale]
    T'  = T + w (b - T),                 w = s^2 / (s^2 + (T - b)^2 + 1e-12)

s^2 is the variance of a texel mean of S independent Bernoulli samples of mean b / scale
(exact for ambient occlusion with independent samples, scale 1); ``kappa`` absorbs the
stratification of the Sobol' set (kappa 0.5: its variance taken as half the independent
one). Where T and b differ by much more than the noise (contacts, intersection curves,
shadow edges) w is small and the texel stays; where they differ by noise it moves most of
the way. A biased estimator: its error (bias included) is what the quality suite measures
(docs/baking.md).

Texels that hold buried samples (refitted afterwards by ``_buried``) and their 8 neighbours
(within a texel of an intersection curve, where the light changes fastest and the refit
leans on the plain means) keep their values, and no blur reaches a buried texel, so the
darkness under an overlapping neighbour never spreads. (The default sampling shrinks no
particle that overlaps a neighbour at all: ``luxel.baking.chunks.particle_denoise``.) The
result is a pure function of the particle's plain means, its buried texels, S and kappa:
deterministic, independent of threads and chunking.
"""

from __future__ import annotations

import numpy as np

from ..config import njit


@njit
def shrink(tex, free, samples, kappa, scale):
    """Shrink the texture ``tex`` (h, w) float32 in place (module docstring).

    ``free`` (h, w) bool: texels holding buried samples (they and their 8 neighbours are
    left as they are); ``samples``: S, the samples per texel of the plain means; ``kappa`` >= 0 (0: no
    change); ``scale``: the largest value of T (1 for ambient occlusion).
    """
    h, w = tex.shape
    if kappa <= 0.0:
        return
    t = tex.astype(np.float64)
    # A texel next to a buried one (within a texel of an intersection curve) keeps its plain
    # mean: the light changes fastest there, and the refit leans on it.
    near = free.copy()
    for i in range(h):
        for j in range(w):
            if free[i, j]:
                for di in range(-1, 2):
                    ii = min(max(i + di, 0), h - 1)
                    for dj in range(-1, 2):
                        jj = j + dj
                        if jj < 0:
                            jj += w
                        elif jj >= w:
                            jj -= w
                        near[ii, jj] = True
    for i in range(h):
        for j in range(w):
            if near[i, j]:
                continue
            acc = 0.0
            wsum = 0.0
            for di in range(-1, 2):
                ii = min(max(i + di, 0), h - 1)
                wi = 2.0 if di == 0 else 1.0
                for dj in range(-1, 2):
                    jj = j + dj
                    if jj < 0:
                        jj += w
                    elif jj >= w:
                        jj -= w
                    if free[ii, jj]:
                        continue
                    wt = wi * (2.0 if dj == 0 else 1.0)
                    acc += wt * t[ii, jj]
                    wsum += wt
            b = acc / wsum
            pb = min(max(b, 0.0), scale)
            s2 = kappa * pb * (scale - pb) / samples
            d = t[i, j] - b
            g = s2 / (s2 + d * d + 1e-12)
            tex[i, j] = t[i, j] + g * (b - t[i, j])
