"""Make tests/data/old_stores/: stores baked part-way by luxel 0.2 (commit cda799e), for
tests/test_bake_old_stores.py (a store made before the 0.3 bake refactoring must resume
bit for bit and render).

Run with the OLD code, once (the output is committed)::

    git worktree add /tmp/luxel-0.2 cda799e
    PYTHONPATH=/tmp/luxel-0.2/src python tests/data/make_old_stores.py

Three interrupted bakes of ``cracked_block(4, 4, 3, seed=0)`` (44 particles, chunks of 8,
4x4 textures): ``ao.zarr`` (AO, 8 samples: 3 of 6 chunks done), ``di_prepass.zarr`` (DI,
2 bounces, gather 3 + 5 samples, sun: interrupted in the pre-pass, 4 of 6 pre-pass chunks
done), ``di_final.zarr`` (the same recipe, pre-pass done, 2 of 6 final chunks done); and
``expected.npz``: what the old code's uninterrupted bakes stored (uint8 codes), per store.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

import luxel
from luxel.bake import (AmbientOcclusion, DiffuseInterreflection, Sun, _check, bake_to_store,
                        neighbours_for, recipe_chunk)
from luxel.scene import examples
from luxel.store import create
from luxel.store import open as open_store

OUT = Path(__file__).parent / "old_stores"
CS, RES = 8, 4
SCENE = examples.cracked_block(4, 4, 3, seed=0)
RECIPES = {
    "ao": dict(model=AmbientOcclusion(), samples=8),
    "di_prepass": dict(model=DiffuseInterreflection(2, 0.8, 1.0, Sun((0.3, 0.2, 1.0), 1.5)),
                       samples=5, prepass_samples=3, seed=4),
}
RECIPES["di_final"] = RECIPES["di_prepass"]


def partial(name: str, prepass_chunks: list[int], final_chunks: list[int]) -> None:
    """Bake only these chunks, as the old bake_to_store does, then stop (as if killed)."""
    kw = RECIPES[name]
    recipe = _check(kw["model"], RES, kw["samples"], kw.get("seed", 0), "latlong", "sobol",
                    None, kw.get("prepass_samples"))
    st = create(OUT / f"{name}.zarr", SCENE)
    params = recipe.params()
    params.pop("luxel_version")
    w = st.begin_bake(0, params, n=st.frame_n(0), res=RES, dtype="uint8",
                      scale=kw["model"].scale(), chunk_size=CS, force=False,
                      prepass=recipe.gathers)
    acc = luxel.accel.build(st.scene[0])
    nb = neighbours_for(acc, kw["model"])
    prev = None
    if recipe.gathers:
        pre = recipe.prepass()
        for c in prepass_chunks:
            s, e = w.chunk_range(c)
            w.write_prepass_chunk(c, recipe_chunk(acc, pre, s, e, nb)[0])
        if len(prepass_chunks) < w.n_chunks:
            return
        prev = w.read_prepass()
    for c in final_chunks:
        s, e = w.chunk_range(c)
        w.write_chunk(c, recipe_chunk(acc, recipe, s, e, nb, prev)[0])


def main() -> None:
    assert luxel.__version__.startswith("0.2"), "run with the old code (luxel 0.2)"
    if OUT.exists():
        shutil.rmtree(OUT)
    OUT.mkdir()
    partial("ao", [], [0, 2, 5])
    partial("di_prepass", [0, 1, 3, 4], [])
    partial("di_final", list(range(6)), [1, 4])
    expected = {}
    for name, kw in RECIPES.items():
        ref = OUT / f"ref_{name}.zarr"
        create(ref, SCENE)
        bake_to_store(ref, resolution=RES, chunk_size=CS, progress=False, **kw)
        expected[name] = open_store(ref).plts(0, decode=False)[0]
        shutil.rmtree(ref)
    np.savez_compressed(OUT / "expected.npz", **expected)


if __name__ == "__main__":
    main()
