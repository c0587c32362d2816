"""Seeded synthetic PLTs for tests and benchmarks (not a physical bake).

The bake is the real source of textures; until its output is at hand, and for fast tests,
:func:`textures` makes fields with the features that matter to compression:

* smooth lat-long fields like the ambient occlusion of a sphere in a packing:
  T(theta, phi) = clip(sum_i w_i max(0, n . a_i)^p_i, 0, 1) over 1-4 lobes (open gaps
  between neighbours) with random directions a_i, exponents p_i in [1, 4];
* a fraction of all-zero textures (buried particles; 20 % by default);
* many near-duplicates: particles come in groups (mean size ``group``) that share their
  lobes up to a small jitter of direction and weight, as neighbours see similar light;
* Monte Carlo noise of a 49-sample estimate (std sqrt(T (1 - T) / 49), drawn uniform),
  then quantisation to the 255 levels of 8-bit storage.

Texel (i, j) follows the luxel convention: theta = (i + 0.5) pi / res from +z,
phi = (j + 0.5) 2 pi / res from +x towards +y.
"""

from __future__ import annotations

import numpy as np


def texel_directions(res: int) -> np.ndarray:
    """(res*res, 3) float32 unit directions of the texel centres (row-major)."""
    th = (np.arange(res) + 0.5) * np.pi / res
    ph = (np.arange(res) + 0.5) * 2 * np.pi / res
    t, p = np.meshgrid(th, ph, indexing="ij")
    d = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1)
    return d.reshape(-1, 3).astype(np.float32)


def textures(n: int, res: int = 16, *, seed: int = 0, zero_fraction: float = 0.2,
             group: float = 8.0, jitter: float = 0.08, samples: int = 49,
             chunk: int = 16384) -> np.ndarray:
    """(n, res, res) float32 synthetic textures, T on the uint8 grid k/255 in [0, 1].

    ``seed`` fixes every bit. ``group`` is the mean number of particles sharing a lobe set,
    ``jitter`` the direction jitter (radians, roughly) within a group, ``samples`` the
    Monte Carlo sample count whose noise is imitated (0 for no noise).
    """
    rng = np.random.default_rng(seed)
    dirs = texel_directions(res)  # (D, 3)
    n_groups = max(1, int(round(n / group)))
    L = 4
    g_dir = rng.normal(size=(n_groups, L, 3)).astype(np.float32)
    g_dir /= np.linalg.norm(g_dir, axis=-1, keepdims=True)
    g_w = rng.uniform(0.2, 1.0, size=(n_groups, L)).astype(np.float32)
    g_w *= rng.random((n_groups, L)) < np.array([1.0, 0.7, 0.4, 0.2])  # 1 to 4 lobes
    g_p = rng.uniform(1.0, 4.0, size=(n_groups, L)).astype(np.float32)
    member = rng.integers(0, n_groups, size=n)
    zero = rng.random(n) < zero_fraction
    out = np.zeros((n, res * res), dtype=np.float32)
    for s in range(0, n, chunk):
        e = min(n, s + chunk)
        g = member[s:e]
        a = g_dir[g] + rng.normal(scale=jitter, size=(e - s, L, 3)).astype(np.float32)
        a /= np.linalg.norm(a, axis=-1, keepdims=True)
        w = g_w[g] * rng.uniform(0.9, 1.1, size=(e - s, L)).astype(np.float32)
        cos = np.maximum(np.einsum("nlc,dc->nld", a, dirs), 0.0)
        t = np.einsum("nl,nld->nd", w, cos ** g_p[g][:, :, None])
        np.clip(t, 0.0, 1.0, out=t)
        if samples > 0:
            sd = np.sqrt(t * (1.0 - t) / samples)
            t += np.sqrt(3.0) * sd * rng.uniform(-1.0, 1.0, size=t.shape).astype(np.float32)
            np.clip(t, 0.0, 1.0, out=t)
        t = np.round(t * 255.0) / 255.0
        t[zero[s:e]] = 0.0
        out[s:e] = t
    return out.reshape(n, res, res)
