"""luxel: global illumination for interactive visualization of large particle data sets.

API index
=========

Scenes and files
    :class:`Scene`, :class:`Frame` — validated, immutable particle data (one or more frames)
    :func:`read` — open a particle file (npz/npy, XYZ/extXYZ, LAMMPS dump and data, GSD, HDF5, CSV)
    :mod:`luxel.scene.examples` — seeded example scenes (cube4, cracked_block, gas, ...)
Acceleration
    :func:`luxel.accel.build` — grid/BVH over spheres; closest-hit and any-hit ray queries
Baking (precomputed luminance textures)
    :func:`bake` — in memory; :func:`luxel.bake.bake_to_store` — into a store, resumable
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
    :func:`luxel.render.diff` — RMSE, PSNR, SSIM of two images over their foreground
Viewer
    :func:`luxel.view.serve` (``luxel view``) — the WebGL2 viewer in the browser
    :func:`show` — the same viewer in a Jupyter notebook
Configuration
    :func:`luxel.config.threads` — thread count for the parallel kernels
Errors
    :mod:`luxel.errors` — SceneError, ReadError, CameraError, RenderError (all LuxelError)
"""

from __future__ import annotations

from . import errors
from .bake.models import AmbientOcclusion, DiffuseInterreflection, Sun
from .render import Camera, Phong, render, write_npy, write_png
from .scene import Frame, Scene, examples

__version__ = "0.2.0"

__all__ = ["AmbientOcclusion", "Camera", "DiffuseInterreflection", "Frame", "Phong", "Scene",
           "Sun", "bake", "errors", "examples", "open", "read", "render", "show", "write_npy",
           "write_png", "__version__"]


def open(path, mode="r"):  # noqa: A001 - luxel.open(store) as in the issue
    """Open a luxel store (see :func:`luxel.store.open`): ``.scene``, ``.plts(frame)``, ..."""
    from .store import open as _open

    return _open(path, mode=mode)


def bake(scene, model, resolution=16, samples=None, seed=0, frames=None, progress=True, **kw):
    """Bake luminance textures in memory (see :func:`luxel.bake.bake`)."""
    from .bake import bake as _bake

    return _bake(scene, model, resolution, samples, seed, frames, progress, **kw)


def read(path, format=None, **options):  # noqa: A002 - mirrors luxel.io.read
    """Open a particle file as a :class:`Scene` (see :func:`luxel.io.read`)."""
    from .io import read as _read

    return _read(path, format=format, **options)


def show(data, height=600, **options):
    """Embed the viewer for a store (path or Store) or a Scene in a Jupyter notebook
    (see :func:`luxel.view.show`; needs ``luxel[notebook]``)."""
    from .view import show as _show

    return _show(data, height=height, **options)
