"""The quality bar of the default sample counts (docs/baking.md, "The quality suite"), on
scenes of the suite small enough for brute force: the default AO bake's RMSE against an
independent NumPy reference is no worse than that of 49 independent random samples per texel.

For AO one sample is a Bernoulli draw of mean T, so the bar's MSE is exactly
mean(T (1 - T)) / 49, and the reference's own noise, mean(T (1 - T)) / n_ref, is taken out
of the RMSE measured against it. The full suite, every model and both estimators are
bench/bench_bake.py --suite (minutes, not a test).

Only texels clear of every other sphere are compared: a texel that holds buried samples is
refitted to the visible ones (luxel.baking._buried, docs/baking.md "Overlapping spheres"),
so the plain texel mean that the brute force estimates is not what it holds.
"""

from dataclasses import replace

import numpy as np
import pytest

from luxel.baking import AmbientOcclusion, Recipe, bake_frame
from luxel.scene import examples

from .naive import ao_monte_carlo, clear_texels

# The default resolution: the default sampling's shrinkage blurs over 3x3 texels, whose bias
# grows with the texel size (at 8x8 the pair misses the bar by 9%: docs/baking.md).
RES = 16
N_REF = 1024


def _reference(frame, particles, seed=11):
    rng = np.random.default_rng(seed)
    return np.stack([ao_monte_carlo(frame.positions, frame.radii, int(p), RES, RES, N_REF, rng)
                     for p in particles])


def _clear(frame, particles):
    return np.stack([clear_texels(frame.positions, frame.radii, int(p), RES, RES)
                     for p in particles])


def _rmse(frame, particles, ref, recipe, seeds):
    clear = _clear(frame, particles)
    noise = float(np.mean((ref * (1 - ref))[clear])) / N_REF
    out = []
    for s in seeds:
        tex = bake_frame(frame, replace(recipe, resolution=RES, seed=s))[particles]
        out.append(np.sqrt(max(float(np.mean(((tex - ref) ** 2)[clear])) - noise, 0.0)))
    return float(np.mean(out))


@pytest.mark.parametrize("scene, particles", [
    (examples.pair(1.6), [0, 1]),                       # overlapping: a buried cap
    (examples.packing(4, 4, 3, radius=0.9), [40, 41, 45, 46, 37]),  # gaps: top layer, and below
])
def test_default_ao_meets_the_bar(scene, particles):
    frame = scene[0]
    ref = _reference(frame, particles)
    bar = np.sqrt(float(np.mean((ref * (1 - ref))[_clear(frame, particles)])) / 49)
    ours = _rmse(frame, particles, ref, Recipe(AmbientOcclusion()), range(1, 9))
    assert ours <= bar, (ours, bar)
    # The bar is what 49 independent samples give (luxel's sampler="random").
    iid = _rmse(frame, particles, ref, Recipe(AmbientOcclusion(), samples=49, sampler="random"),
                range(1, 9))
    assert iid == pytest.approx(bar, rel=0.08)
