"""Same inputs and seed -> the same bits, whatever the threads, chunk size or frame split."""

import numpy as np
import pytest

from luxel.baking import AmbientOcclusion, BakeError, DiffuseInterreflection, Sun, bake
from luxel.scene import examples


@pytest.mark.parametrize("model", [AmbientOcclusion(), AmbientOcclusion(max_distance=2.5),
                                   DiffuseInterreflection(bounces=2, sun=Sun((0.2, 0.3, 1.0)))])
def test_threads_and_chunks_do_not_change_bits(model):
    f = examples.cracked_block(6, 5, 4, seed=4)
    kw = dict(resolution=8, samples=8, seed=11, progress=False)
    a = bake(f, model, threads=1, chunk_size=4096, **kw).textures
    b = bake(f, model, threads=2, chunk_size=7, **kw).textures
    c = bake(f, model, threads=2, chunk_size=1, **kw).textures
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    d = bake(f, model, threads=2, seed=12, **{k: v for k, v in kw.items() if k != "seed"}).textures
    assert not np.array_equal(a, d)  # the seed matters


def test_multiple_frames():
    s = examples.cracked_block(4, 4, 3, seed=0)
    p = bake(s, AmbientOcclusion(), resolution=4, samples=4, frames=[0], progress=False)
    assert p.textures.shape == (len(s[0]), 4, 4) and p.frames == (0,)
    assert p.params["samples"] == 4 and p.params["model"] == "ao"


@pytest.mark.parametrize("kw, match", [
    (dict(resolution=1), "resolution"),
    (dict(samples=0), "samples"),
    (dict(seed=-1), "seed"),
    (dict(parametrization="cube"), "parametrization"),
    (dict(sampler="halton"), "sampler"),
])
def test_bad_parameters(kw, match):
    with pytest.raises(BakeError, match=match):
        bake(examples.cube4(), AmbientOcclusion(), progress=False, **kw)


def test_bad_models():
    with pytest.raises(BakeError):
        DiffuseInterreflection(albedo=1.5)
    with pytest.raises(BakeError):
        DiffuseInterreflection(bounces=-1)
    with pytest.raises(BakeError):
        DiffuseInterreflection(sky=0.0)
    with pytest.raises(BakeError):
        Sun((0, 0, 0))
    with pytest.raises(BakeError):
        AmbientOcclusion(max_distance=0)
