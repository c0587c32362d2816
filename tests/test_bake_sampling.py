"""The samplers: stratification of the randomised Sobol' points, uniformity, keyed RNG,
texel geometry and cosine-weighted directions (statistical tests with fixed seeds)."""

import math

import numpy as np
import pytest

from luxel._rng import hash_key, uniform_np
from luxel._sphere import (EQUAL_AREA, LATLONG, cosine_direction, normal_to_texcoord,
                           row_z_bounds, texel_normal)
from luxel.baking._kernels import SAMPLER_RANDOM, SAMPLER_SOBOL, _sample4
from luxel._sampling import sobol_table


def _points(sampler, key, n, m):
    table = sobol_table(n)
    return np.array([_sample4(table, np.uint64(key), k, sampler, m) for k in range(n)])


@pytest.mark.parametrize("key", [1, 99, 2**40 + 7])
def test_sobol_points_are_nets(key):
    n, m = 32, 5
    p = _points(SAMPLER_SOBOL, hash_key(0, key, 0, 0), n, m)
    assert p.min() > 0 and p.max() < 1
    for d in range(4):  # one point in each 1/32 of every axis
        assert np.array_equal(np.sort((p[:, d] * n).astype(int)), np.arange(n))
    def boxes(a, b, bits_a, vol_bits):
        ia = (p[:, a] * 2**bits_a).astype(int)
        ib = (p[:, b] * 2 ** (vol_bits - bits_a)).astype(int)
        return len(set(zip(ia, ib)))

    for bits_a in range(m + 1):  # dims 0-1 (the direction): a (0, 5, 2)-net
        assert boxes(0, 1, bits_a, m) == n
    for bits_a in range(m):  # dims 2-3 (the position): a (1, 5, 2)-net, 2 per box of 1/16
        assert boxes(2, 3, bits_a, m - 1) == n // 2


def test_random_sampler_is_uniform():
    p = _points(SAMPLER_RANDOM, hash_key(3, 1, 0, 0), 4000, 12)
    for d in range(4):
        counts = np.histogram(p[:, d], bins=20, range=(0, 1))[0]
        chi2 = ((counts - 200) ** 2 / 200).sum()
        assert chi2 < 45  # 19 dof: p ~ 0.001
    assert abs(np.corrcoef(p[:, 0], p[:, 1])[0, 1]) < 0.06


def test_counter_rng_is_keyed_and_uniform():
    a = uniform_np(5, np.arange(2000), 3, 4, 0)
    b = uniform_np(5, np.arange(2000), 3, 4, 0)
    c = uniform_np(6, np.arange(2000), 3, 4, 0)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert abs(a.mean() - 0.5) < 0.03 and 0 <= a.min() and a.max() < 1


@pytest.mark.parametrize("param", [LATLONG, EQUAL_AREA])
def test_texel_geometry_round_trips(param):
    h = w = 16
    rng = np.random.default_rng(0)
    for _ in range(300):
        i, j = rng.integers(0, h), rng.integers(0, w)
        u0, u1 = rng.random(2)
        n = np.array(texel_normal(i, j, h, w, param, u0, u1))
        assert abs(np.linalg.norm(n) - 1) < 1e-12
        row, col = normal_to_texcoord(*n, h, w, param)
        assert i <= row < i + 1 + 1e-9 and j <= col < j + 1 + 1e-9
    if param == EQUAL_AREA:
        areas = [row_z_bounds(i, h, param)[0] - row_z_bounds(i, h, param)[1] for i in range(h)]
        assert np.allclose(areas, 2 / h)


def test_texel_points_are_area_uniform():
    # Uniform u0 must give a uniform z inside the texel's band (area-uniform on the sphere).
    zs = np.array([texel_normal(3, 5, 16, 16, LATLONG, u, 0.5)[2] for u in np.linspace(0, 1, 11)])
    assert np.allclose(np.diff(zs), np.diff(zs)[0])


def test_cosine_directions_have_cosine_density():
    rng = np.random.default_rng(1)
    n = np.array([0.3, -0.4, 0.866])
    n /= np.linalg.norm(n)
    d = np.array([cosine_direction(*n, *rng.random(2)) for _ in range(20000)])
    c = d @ n
    assert np.all(c >= 0) and np.allclose(np.linalg.norm(d, axis=1), 1)
    # cos(theta) of a cosine-weighted direction has density 2c: mean 2/3, mean of c^2 1/2.
    assert abs(c.mean() - 2 / 3) < 0.01 and abs((c**2).mean() - 0.5) < 0.01
    # Azimuth about n is uniform.
    t = np.cross(n, [1, 0, 0])
    t /= np.linalg.norm(t)
    phi = np.arctan2(d @ np.cross(n, t), d @ t)
    counts = np.histogram(phi, bins=16, range=(-math.pi, math.pi))[0]
    assert ((counts - 1250) ** 2 / 1250).sum() < 40
