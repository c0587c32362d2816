"""Stores baked part-way by luxel 0.2 (before the Recipe and the one chunk loop) resume
with today's code bit for bit, and render.

The stores in tests/data/old_stores/ were made by the 0.2 code (commit cda799e) with
tests/data/make_old_stores.py, which also saved what 0.2's uninterrupted bakes stored
(``expected.npz``): the resumed textures must be those bits, and those of an uninterrupted
bake by today's code.
"""

import shutil
from pathlib import Path

import numpy as np
import pytest

import luxel
from luxel.baking import AmbientOcclusion, DiffuseInterreflection, Recipe, Sun, bake_to_store
from luxel.store import create
from luxel.store import open as open_store

DATA = Path(__file__).parent / "data" / "old_stores"
DI = DiffuseInterreflection(2, 0.8, 1.0, Sun((0.3, 0.2, 1.0), 1.5))
RECIPES = {"ao": Recipe(AmbientOcclusion(), 4, samples=8),
           "di_prepass": Recipe(DI, 4, samples=5, prepass_samples=3, seed=4)}
RECIPES["di_final"] = RECIPES["di_prepass"]
CLI = {"ao": ["--model", "ao"],
       "di_prepass": ["--model", "di", "--bounces", "2", "--sun", "0.3,0.2,1.0:1.5", "--seed", "4"]}
CLI["di_final"] = CLI["di_prepass"]


def _copy(name: str, tmp_path: Path) -> Path:
    dst = tmp_path / f"{name}.zarr"
    shutil.copytree(DATA / f"{name}.zarr", dst)
    return dst


@pytest.fixture(scope="module")
def expected():
    with np.load(DATA / "expected.npz") as z:
        return {k: z[k] for k in z.files}


@pytest.mark.parametrize("name", ["ao", "di_prepass", "di_final"])
def test_old_store_resumes_bit_for_bit(name, tmp_path, expected):
    st = open_store(_copy(name, tmp_path), mode="r+")
    status = st.plt_status(0)
    assert status["luxel_version"] == "0.2.0" and not status["complete"]
    res = bake_to_store(st, RECIPES[name], chunk_size=8, progress=False)
    assert res["chunks_baked"] == status["n_chunks"] - status["chunks_done"]
    got = open_store(st.path).plts(0, decode=False)
    np.testing.assert_array_equal(got.textures, expected[name])  # 0.2's uninterrupted bake
    ref = create(tmp_path / "ref.zarr", st.scene)
    bake_to_store(ref, RECIPES[name], chunk_size=8, progress=False)
    np.testing.assert_array_equal(open_store(ref.path).plts(0, decode=False).textures,
                                  got.textures)  # today's uninterrupted bake
    assert Recipe.from_params(got.params) == RECIPES[name]  # the provenance, read back


@pytest.mark.parametrize("name", ["ao", "di_final"])
def test_old_store_resumes_from_the_cli_and_renders(name, tmp_path, expected):
    # The command that started it, with the default sampling: it continues with the
    # store's own sample counts, then the store renders as an uninterrupted one does.
    from luxel.cli import main

    path = _copy(name, tmp_path)
    assert main(["bake", str(path), "--res", "4", "--chunk-size", "8", "-q", *CLI[name]]) == 0
    st = open_store(path)
    np.testing.assert_array_equal(st.plts(0, decode=False).textures, expected[name])
    ref = create(tmp_path / "ref.zarr", st.scene)
    bake_to_store(ref, RECIPES[name], chunk_size=8, progress=False)
    cam = luxel.Camera.fit(st.scene[0], width=48, height=36)
    img = luxel.render(st, cam, "plt")
    np.testing.assert_array_equal(img, luxel.render(open_store(ref.path), cam, "plt"))
    assert np.count_nonzero(img) > 0
