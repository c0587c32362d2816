"""luxel.baking.Recipe (validated once, defaults resolved, small and picklable), the one
PLTs type wherever textures come from, and the split of error wording between the library
(parameters) and the CLI (flags)."""

import ast
import pickle
import re
from pathlib import Path

import numpy as np
import pytest

import luxel
from luxel.baking import (AmbientOcclusion, BakeError, DiffuseInterreflection, PLTs, Recipe,
                          Sun, bake, bake_frame, bake_to_store)
from luxel.cli._util import in_flags
from luxel.compress import cull, pca, vq
from luxel.scene import examples
from luxel.store import create
from luxel.store import open as open_store


def test_defaults_are_resolved_when_made():
    r = Recipe(AmbientOcclusion())
    assert (r.samples, r.counts, r.denoise, r.ao_estimator) == (8, "neighbours", 0.5, "split")
    r = Recipe(AmbientOcclusion(), ao_estimator="rays")  # session 8's default
    assert (r.samples, r.counts, r.denoise) == (24, "neighbours", 0.5)
    assert Recipe(AmbientOcclusion(), samples=None, counts="uniform", denoise=0.0).samples == 36
    r = Recipe(DiffuseInterreflection(3))
    assert (r.estimator, r.prepass_samples, r.samples, r.counts, r.denoise, r.gathers) == (
        "gather", 4, 13, "overlaps", 1.0, True)
    r = Recipe(DiffuseInterreflection(3), estimator="path")
    assert (r.samples, r.prepass_samples, r.counts, r.gathers) == (27, None, "overlaps", False)
    # Any sampling field given: the plain estimator's counts (the defaults before session 9).
    r = Recipe(DiffuseInterreflection(3), denoise=0.0)
    assert (r.samples, r.prepass_samples, r.counts) == (20, 6, "uniform")
    r = Recipe(DiffuseInterreflection(0), estimator="gather")
    assert (r.estimator, r.samples, r.prepass_samples) == ("path", 36, None)
    # Equal when they bake the same bits.
    same = Recipe(AmbientOcclusion(), samples=8, counts="neighbours", denoise=0.5,
                  ao_estimator="split")
    assert same == Recipe(AmbientOcclusion()) and hash(same) == hash(Recipe(AmbientOcclusion()))
    assert Recipe(AmbientOcclusion(), samples=8) != Recipe(AmbientOcclusion())  # plain


def test_frozen_small_and_picklable():
    r = Recipe(DiffuseInterreflection(2, sun=Sun((0, 0, 1), 2.0)), 8, seed=3)
    with pytest.raises(AttributeError):
        r.samples = 4  # type: ignore[misc]
    blob = pickle.dumps(r)
    assert len(blob) < 1000 and pickle.loads(blob) == r  # what a cluster sends to workers
    assert Recipe.from_params(r.params()) == r and Recipe.from_params(r.prepass().params())


@pytest.mark.parametrize("kw, match", [
    (dict(resolution=1), "resolution"), (dict(samples=0), "samples"),
    (dict(samples=True), "samples"), (dict(seed=-1), "seed"), (dict(seed=2**63), "seed"),
    (dict(parametrization="cube"), "parametrization"), (dict(sampler="halton"), "sampler"),
    (dict(estimator="gather"), "estimator='gather' is for diffuse"),
    (dict(prepass_samples=4), "prepass_samples is for diffuse"),
])
def test_invalid_recipes_are_refused_when_made(kw, match):
    with pytest.raises(BakeError, match=match):
        Recipe(AmbientOcclusion(), **kw)
    with pytest.raises(BakeError, match="model must be"):
        Recipe("ao")  # type: ignore[arg-type]


def test_recipe_or_keywords_not_both():
    f = examples.cube4()
    r = Recipe(AmbientOcclusion(), 4, samples=4)
    a = bake(f, r, progress=False)
    b = bake(f, AmbientOcclusion(), resolution=4, samples=4, progress=False)
    np.testing.assert_array_equal(a.textures, b.textures)
    assert a.params == b.params
    np.testing.assert_array_equal(bake_frame(f[0], r), a.textures)
    with pytest.raises(BakeError, match="not both.*samples"):
        bake(f, r, samples=8, progress=False)


def test_one_plts_type(tmp_path):
    f = examples.cracked_block(4, 4, 3, seed=0)
    r = Recipe(AmbientOcclusion(), 4, samples=4)
    mem = bake(f, r, progress=False)
    st = create(tmp_path / "s.zarr", f)
    bake_to_store(st, r, chunk_size=16, progress=False)
    got = open_store(st.path).plts(0)
    assert isinstance(mem, PLTs) and isinstance(got, PLTs) and PLTs is luxel.store.PLTs
    assert got.frames == (0,) and got.done is None and got.complete
    assert got.params == r.params(version=False)  # the store records the version itself
    assert mem.params == r.params()
    assert np.abs(got.textures - mem.textures).max() <= 0.5 / 255 + 1e-6
    codes = open_store(st.path).plts(0, decode=False)
    # To float32 rounding (the store decodes in float64, then rounds; overlapping particles'
    # refitted texels are not multiples of 1/samples).
    np.testing.assert_allclose(codes.textures * np.float32(codes.scale / 255), got.textures,
                               rtol=2e-7, atol=0)
    part = open_store(st.path).plts(0, allow_incomplete=True)
    assert part.done.shape == (len(f[0]),) and part.done.all()
    with pytest.warns(DeprecationWarning, match="PLTs"):
        t, p = open_store(st.path).plts(0)  # the 0.2 tuple, until 0.4
    np.testing.assert_array_equal(t, got.textures)
    for rep in (cull(got.textures), pca(got.textures, 4), vq(got.textures, ratio=4)):
        dec = rep.plts(got.params, frame=0)
        assert isinstance(dec, PLTs) and dec.frames == (0,)
        np.testing.assert_array_equal(dec.textures, rep.decode())
        assert dec.params["samples"] == 4 and dec.params["representation"] == rep.params


def test_in_flags_maps_parameters_to_flags():
    assert in_flags("store has ao bake with samples=32; you asked samples=64; pass force=True "
                    "to discard it") == ("store has ao bake with --samples 32; you asked "
                                         "--samples 64; use --force to discard it")
    assert in_flags("use estimator='path' or a brighter sky") == "use --estimator path or a brighter sky"
    assert in_flags("bounces=0 has no pre-pass; leave prepass_samples out") == \
        "--bounces 0 has no pre-pass; leave --prepass-samples out"
    assert in_flags("6 + 20 samples (gather)") == "6 + 20 samples (gather)"


def test_cli_words_library_errors_in_flags(tmp_path, capsys):
    from luxel.cli import main

    f = examples.cracked_block(4, 4, 3, seed=0)[0]
    inp = tmp_path / "in.npz"
    np.savez(inp, positions=f.positions, radii=f.radii)
    out = tmp_path / "out.zarr"
    assert main(["bake", str(inp), "-o", str(out), "--model", "di", "--bounces", "0",
                 "--prepass-samples", "3", "-q"]) == 1
    err = capsys.readouterr().err
    assert "leave --prepass-samples out" in err and "prepass_samples" not in err
    assert not out.exists()  # refused before anything was written
    assert main(["bake", str(inp), "-o", str(out), "--res", "4", "--samples", "4", "-q"]) == 0
    assert main(["bake", str(inp), "-o", str(out), "--res", "4", "--samples", "5", "-q"]) == 1
    err = capsys.readouterr().err
    assert "--samples 4" in err and "use --force" in err and "force=True" not in err
    with pytest.raises(SystemExit) as exc:
        main(["bake", str(inp), "--res", "4", "-q"])  # a particle file and no -o
    assert exc.value.code == 2 and "give -o OUT.zarr" in capsys.readouterr().err


def test_library_messages_quote_no_flags():
    # The library speaks of parameters; only luxel.cli names flags.
    root = Path(luxel.__file__).parent
    for sub in ("baking", "store", "compress"):
        for path in (root / sub).glob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Constant) and isinstance(node.value, str):
                    assert not re.search(r"(?<![-\w])--[a-z]", node.value), (path, node.value)
