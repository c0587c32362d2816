"""The front doors: documented dotted paths after a bare ``import luxel``, no name shared by a
function and a module, the 0.2 spellings (deprecated), and the one table of shadings."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
import subprocess
import sys
import types
import warnings
from pathlib import Path

import numpy as np
import pytest

import luxel

ROOT = Path(__file__).resolve().parents[1]
# The spellings luxel 0.3 renamed (documented as such in luxel/__init__.py): not checked as
# current paths.
OLD = re.compile(r"^luxel\.(bake|render)\.|^luxel\.compress\.(vq|pca|cull)\.|^luxel\.render\.diff$")


def documented_paths() -> list[str]:
    """Every ``luxel.x.y`` written in the README, docs/ and the package docstring."""
    texts = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    found = set()
    for t in texts:
        # Not the page's JavaScript object (`window.luxel.benchmark`, docs on the viewer).
        found |= set(re.findall(r"(?<![.\w])luxel(?:\.[A-Za-z_][A-Za-z_0-9]*)+", t.read_text()))
    found |= set(re.findall(r"\bluxel(?:\.[A-Za-z_][A-Za-z_0-9]*)+", luxel.__doc__))
    # File names (luxel.toml) and prose ends ("luxel.") are not paths.
    return sorted(p for p in found if not OLD.search(p) and not p.endswith((".md", ".py", ".toml",
                                                                                ".json", ".zarr")))


def test_every_documented_dotted_path_works_after_a_bare_import():
    paths = documented_paths()
    assert len(paths) > 30  # the check reads the docs at all
    code = ("import luxel, sys\n"
            "bad = []\n"
            f"for p in {paths!r}:\n"
            "    obj = luxel\n"
            "    try:\n"
            "        for part in p.split('.')[1:]:\n"
            "            obj = getattr(obj, part)\n"
            "    except AttributeError as exc:\n"
            "        bad.append(f'{p}: {exc}')\n"
            "print('\\n'.join(bad)); sys.exit(1 if bad else 0)\n")
    # A fresh interpreter: nothing imported beforehand by other tests.
    r = subprocess.run([sys.executable, "-W", "error::DeprecationWarning", "-c", code],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr


def _modules():
    for m in pkgutil.walk_packages(luxel.__path__, "luxel."):
        if m.name.startswith("luxel.cli"):  # CLI modules: a parser and run()
            continue
        yield m.name, m.ispkg


def test_no_function_shares_a_name_with_a_module():
    clashes = []
    for name, ispkg in _modules():
        if not ispkg:
            continue
        pkg = importlib.import_module(name)
        subs = {m.name for m in pkgutil.iter_modules(pkg.__path__)}
        for attr, val in vars(pkg).items():
            if attr in subs and not isinstance(val, types.ModuleType):
                clashes.append(f"{name}.{attr}")
    subs = {m.name for m in pkgutil.iter_modules(luxel.__path__)}
    for attr in ("bake", "render", "open", "read", "show"):
        assert attr not in subs, f"luxel.{attr} is a module"
    assert not clashes, clashes


def test_submodule_import_does_not_replace_the_function():
    import luxel.compress.quantization  # noqa: F401
    import luxel.rendering.comparison  # noqa: F401

    assert callable(luxel.compress.vq) and inspect.isfunction(luxel.compress.vq)
    assert inspect.isfunction(luxel.rendering.diff)
    assert callable(luxel.bake) and callable(luxel.render)


def test_old_spellings_warn_and_are_the_new_objects():
    import luxel.baking
    import luxel.rendering

    with pytest.warns(DeprecationWarning, match="luxel.baking.bake_to_store"):
        assert luxel.bake.bake_to_store is luxel.baking.bake_to_store
    with pytest.warns(DeprecationWarning, match="luxel.rendering.Camera"):
        assert luxel.render.Camera is luxel.Camera
    with pytest.warns(DeprecationWarning):
        from luxel.render.colors import resolve_colors
    assert resolve_colors is luxel.rendering.colors.resolve_colors
    with pytest.warns(DeprecationWarning):
        import luxel.bake.models as m
    assert m is luxel.baking.models and m.AmbientOcclusion is luxel.AmbientOcclusion
    with pytest.warns(DeprecationWarning):
        from luxel.compress.pca import moments
    assert moments is luxel.compress.principal.moments
    with pytest.warns(DeprecationWarning):
        from luxel.render.diff import diff
    assert diff is luxel.rendering.diff
    with pytest.warns(DeprecationWarning, match="luxel.cli.bake.prepare_store"):
        assert luxel.bake.prepare_store is luxel.cli.bake.prepare_store


def test_friendly_functions_do_not_warn():
    f = luxel.examples.cube4()[0]
    cam = luxel.Camera.fit(f, width=16, height=12)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        img = luxel.render(f, cam, "phong")
        plts = luxel.bake(f, luxel.AmbientOcclusion(), resolution=4, samples=2, progress=False)
    assert img.shape == (12, 16, 3) and plts.textures.shape == (64, 4, 4)
    assert isinstance(plts, luxel.PLTs) and plts.params["samples"] == 2
    assert luxel.Recipe(luxel.AmbientOcclusion()).samples == 8
    assert inspect.signature(luxel.render).parameters["shading"].default == "phong"
    assert "Render one frame" in luxel.render.__doc__


def test_error_classes_live_in_one_module():
    from luxel import errors

    for mod, cls in (("luxel.baking", "BakeError"), ("luxel.store", "StoreError"),
                     ("luxel.compress", "CompressError"), ("luxel.view.data", "ViewError")):
        assert getattr(importlib.import_module(mod), cls) is getattr(errors, cls)
        assert issubclass(getattr(errors, cls), errors.LuxelError)
    found = []
    for name, _ in _modules():
        mod = importlib.import_module(name)
        for attr, val in vars(mod).items():
            if (isinstance(val, type) and issubclass(val, Exception)
                    and val.__module__ == name and name != "luxel.errors"):
                found.append(f"{name}.{attr}")
    assert not found, f"error classes outside luxel.errors: {found}"


# --------------------------------------------------------------------------- the table

def _toy(p):
    """A toy shading: grey by depth (near white, far black), background as given."""
    fg = p.hits >= 0
    d = p.depth[fg]
    p.image[...] = p.background
    p.image[fg] = (1.0 - (d - d.min()) / max(d.max() - d.min(), 1e-12))[:, None]


def test_a_shading_added_through_the_table_renders_from_the_cli(tmp_path, monkeypatch):
    from luxel.cli import main
    from luxel.rendering import Shading, register, shadings

    monkeypatch.setattr(shadings, "SHADINGS", dict(shadings.SHADINGS))
    register(Shading("toy-depth", "grey by depth", _toy))
    f = luxel.examples.cube4()[0]
    src = tmp_path / "cube.npz"
    np.savez(src, positions=f.positions, radii=f.radii)
    out = tmp_path / "toy.npy"
    assert main(["render", str(src), "--shading", "toy-depth", "--size", "40x30", "--aa", "1",
                 "--npy", str(out), "-o", str(tmp_path / "toy.png"), "-q"]) == 0
    img = np.load(out)
    scene = luxel.read(src)
    cam = luxel.Camera.fit(scene[0], width=40, height=30)
    want, hits = luxel.render(scene, cam, "toy-depth", return_hits=True)
    np.testing.assert_array_equal(img, want)
    fg = hits >= 0
    assert fg.any() and (~fg).any()
    assert img[fg].min() == 0.0 and img[fg].max() == 1.0
    np.testing.assert_array_equal(img[~fg], 1.0)


def test_option_applicability_comes_from_the_table(tmp_path, monkeypatch, capsys):
    from luxel.cli import main
    from luxel.rendering import Shading, register, shadings

    monkeypatch.setattr(shadings, "SHADINGS", dict(shadings.SHADINGS))
    register(Shading("toy-lit", "lit toy", _toy, lit=True))
    f = luxel.examples.cube4()[0]
    src = tmp_path / "cube.npz"
    np.savez(src, positions=f.positions, radii=f.radii)
    with pytest.raises(SystemExit) as e:
        main(["render", str(src), "--shading", "toy-lit", "--samples", "4", "-q"])
    assert e.value.code == 2
    assert "--samples apply to --shading reference-ao/reference-di" in capsys.readouterr().err
    assert main(["render", str(src), "--shading", "toy-lit", "--light", "0,1,1", "--size",
                 "8x8", "-o", str(tmp_path / "l.png"), "-q"]) == 0


def test_old_module_spellings_never_replace_functions_and_pickle_as_them():
    import copy
    import pickle

    with pytest.warns(DeprecationWarning):
        from luxel.compress.vq import VQ  # noqa: F401 - 0.2's spelling of the module
    import luxel.compress.pca  # noqa: F401

    assert inspect.isfunction(luxel.compress.vq) and inspect.isfunction(luxel.compress.pca)
    for alias, fn in ((luxel.render, luxel.rendering.render), (luxel.bake, luxel.baking.bake)):
        assert pickle.loads(pickle.dumps(alias)) is fn
        assert copy.deepcopy(alias) is alias and copy.copy(alias) is alias
    with pytest.warns(DeprecationWarning, match="renderer_for"):
        acc = luxel.render.accel_for(luxel.examples.cube4()[0])
    assert len(acc.radii) == 64
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        dir(luxel.render)  # lists nothing deprecated: help() and inspect do not warn
