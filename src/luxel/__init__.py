"""luxel: global illumination for interactive visualization of large particle data sets.

API index
=========

Every dotted path below works after a plain ``import luxel`` (subpackages load on first
use). The friendly functions ``luxel.read``, ``luxel.open``, ``luxel.bake``,
``luxel.render`` and ``luxel.show`` are the front doors; the stages are the subpackages
``luxel.scene``, ``luxel.io``, ``luxel.accel``, ``luxel.baking``, ``luxel.store``,
``luxel.compress``, ``luxel.rendering``, ``luxel.view``.

Scenes and files
    :class:`Scene`, :class:`Frame` — validated, immutable particle data (one or more frames)
    :func:`read` — open a particle file (npz/npy, XYZ/extXYZ, LAMMPS dump and data, GSD, HDF5, CSV;
    through MDAnalysis, ASE and meshio: PDB, mmCIF, GRO, XTC, TRR, DCD, AMBER NetCDF, POSCAR,
    XDATCAR, CIF, CFG, VTK; Gadget/AREPO HDF5 snapshots)
    :func:`from_ase`, :func:`from_mdanalysis`, :func:`from_mdtraj`, :func:`from_ovito` — scenes
    from those libraries' objects (optional dependencies, imported when called)
    :mod:`luxel.scene.examples` — seeded example scenes (cube4, cracked_block, gas, ...)
Acceleration
    :func:`luxel.accel.build` — grid/BVH over spheres; closest-hit and any-hit ray queries
Baking (precomputed luminance textures)
    :class:`Recipe` — how to bake (model, resolution, samples, estimator, seed, ...), validated
    when made, recorded in every store; :func:`bake` — in memory, returns :class:`PLTs`;
    :func:`luxel.baking.bake_to_store` — into a store, resumable
    :class:`AmbientOcclusion`, :class:`DiffuseInterreflection`, :class:`Sun` — shading models
Store
    :func:`open` — a Zarr v3 store holding the scene, PLTs and compressed representations
Compression
    :mod:`luxel.compress` — ``cull``, ``vq``, ``pca``; ``compress_store`` (``luxel compress``)
Rendering
    :class:`Camera` — pinhole camera (``Camera.fit`` frames a scene, ``orbit`` for paths)
    :func:`render` — CPU renderer, shading ``phong`` / ``phong-shadows`` / ``plt`` (baked
    textures, raw / VQ / PCA) / ``reference-ao`` / ``reference-di`` (per-pixel Monte Carlo)
    :class:`Phong` — shading parameters
    :func:`write_png`, :func:`write_npy` — image output (8-bit sRGB / linear float32)
    :func:`luxel.rendering.diff` (:mod:`luxel.rendering.comparison`) — RMSE, PSNR, SSIM of two images over their foreground
Viewer
    :func:`luxel.view.serve` (``luxel view``) — the WebGL2 viewer in the browser
    :func:`show` — the same viewer in a Jupyter notebook
Configuration
    :func:`luxel.config.threads` — thread count for the parallel kernels
Errors
    :mod:`luxel.errors` — every error class (SceneError, ReadError, CameraError, RenderError,
    BakeError, StoreError, CompressError, ViewError; all LuxelError)
Renamed in 0.3 (the old spellings work until 0.4, with a DeprecationWarning)
    ``luxel.bake.*`` -> ``luxel.baking.*``, ``luxel.render.*`` -> ``luxel.rendering.*``,
    ``luxel.render.diff`` (module) -> ``luxel.rendering.comparison``, ``luxel.compress.vq`` /
    ``.pca`` / ``.cull`` (modules) -> ``.quantization`` / ``.principal`` / ``.culling``
"""

from __future__ import annotations

import importlib as _importlib
import sys as _sys

from . import errors
from .baking import PLTs, Recipe, bake
from .baking.models import AmbientOcclusion, DiffuseInterreflection, Sun
from .rendering import Camera, Phong, render, write_npy, write_png
from .scene import Frame, Scene, examples

__version__ = "0.3.0"

__all__ = ["AmbientOcclusion", "Camera", "DiffuseInterreflection", "Frame", "PLTs", "Phong",
           "Recipe", "Scene", "Sun", "bake", "errors", "examples", "from_ase", "from_mdanalysis", "from_mdtraj",
           "from_ovito", "open", "read", "render", "show", "write_npy", "write_png", "__version__"]

#: Subpackages and modules reachable as attributes after ``import luxel``, imported on first
#: use (PEP 562), so that ``luxel.compress.vq(...)`` works without ``import luxel.compress``
#: while ``import luxel`` pays only for what it imports above.
_SUBMODULES = frozenset({"accel", "baking", "cli", "compress", "config", "io", "rendering",
                         "scene", "store", "study", "view"})


def __getattr__(name: str):
    if name in _SUBMODULES:
        return _importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | _SUBMODULES)


def open(path, mode="r"):  # noqa: A001 - luxel.open(store), as users type it
    """Open a luxel store (see :func:`luxel.store.open`): ``.scene``, ``.plts(frame)``, ...

    ``mode``: "r" (read only, default) or "r+" (read and write).
    """
    from .store import open as _open

    return _open(path, mode=mode)


def read(path, format=None, **options):  # noqa: A002 - mirrors luxel.io.read
    """Open a particle file as a :class:`Scene` (see :func:`luxel.io.read`)."""
    from .io import read as _read

    return _read(path, format=format, **options)


def from_ase(atoms_or_trajectory, *, radius=None, radii=None):
    """A Scene from an ``ase.Atoms`` or a sequence of them, lazy (see
    :func:`luxel.io.ase_io.from_ase`; needs ``luxel[ase]``). Positions and radii in Å."""
    from .io.ase_io import from_ase as _from

    return _from(atoms_or_trajectory, radius=radius, radii=radii)


def from_mdanalysis(universe_or_atomgroup, *, radius=None, radii=None):
    """A lazy Scene over an MDAnalysis Universe's or AtomGroup's trajectory (see
    :func:`luxel.io.mdanalysis.from_mdanalysis`; needs ``luxel[mdanalysis]``). Å."""
    from .io.mdanalysis import from_mdanalysis as _from

    return _from(universe_or_atomgroup, radius=radius, radii=radii)


def from_mdtraj(trajectory, *, radius=None, radii=None):
    """A lazy Scene over an ``mdtraj.Trajectory`` (see :func:`luxel.io.mdtraj_ovito.from_mdtraj`;
    needs ``luxel[mdtraj]``). Positions and radii in nm."""
    from .io.mdtraj_ovito import from_mdtraj as _from

    return _from(trajectory, radius=radius, radii=radii)


def from_ovito(data_collection_or_pipeline, *, radius=None, radii=None):
    """A Scene from an OVITO DataCollection, or a lazy one over a Pipeline (see
    :func:`luxel.io.mdtraj_ovito.from_ovito`; needs ``luxel[ovito]``)."""
    from .io.mdtraj_ovito import from_ovito as _from

    return _from(data_collection_or_pipeline, radius=radius, radii=radii)


def show(data, height=600, **options):
    """Embed the viewer for a store (path or Store) or a Scene in a Jupyter notebook
    (see :func:`luxel.view.show`; needs ``luxel[notebook]``)."""
    from .view import show as _show

    return _show(data, height=height, **options)


# luxel.bake / luxel.render as the deprecated module spellings of luxel.baking /
# luxel.rendering, still callable as the functions (until 0.4; see _compat.py).
from . import _compat  # noqa: E402

_compat.install(_sys.modules[__name__])
