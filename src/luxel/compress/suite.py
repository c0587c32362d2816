"""A texture suite for the compression benchmarks and tests: real bakes of seeded scenes.

Every input is a seeded scene of :mod:`luxel.scene.examples` baked with
:func:`luxel.baking.bake` (so the textures have the noise, black fraction and duplicates
of real bakes, not of a synthetic model). Inputs are named ``scene-model-samples``:

=============  ===================================================================
scene          what it is
=============  ===================================================================
``dense``      ``cracked_block``: touching unit spheres, mostly occluded (many black)
``gaps``       the same lattice with radius 0.9 (light leaks between spheres)
``gas``        ``gas``: random overlapping spheres at volume fraction 0.1
``clusters``   ``clusters``: Gaussian clumps plus a 1% uniform background
``twosize``    a ``gas``-like mixture of radii 1 and 0.3 (half each)
``overlap``    a jittered simple-cubic block of unit spheres on a 1.8 lattice, so
               neighbours overlap (the bake suite's ``overlapping`` packing)
``molecule``   a crystal of the bake suite's molecule (wwPDB 1YJP at element van der
               Waals radii, Angstrom): its two molecules per cell (space group P 1 21 1)
               tiled over the entry's own unit cell, cut to the whole asymmetric units
               nearest the centre; bonded atoms overlap deeply (needs
               ``luxel[mdanalysis]``)
=============  ===================================================================

models: ``ao`` (ambient occlusion), ``di`` (3-bounce diffuse interreflection, sky
only), ``sun`` (the same with a sun). samples: ``low`` (4 per texel, a quick noisy bake)
or ``default`` (:data:`luxel.baking.recipe.DEFAULT_SAMPLES`).

:func:`textures` bakes one input of ``n`` particles (about ``n``: lattice scenes round
to a whole block); :func:`cached` keeps it in an ``.npy`` under a cache folder (the
benchmarks' ``bench/.cache/suite``), keyed by name, n and seed. :func:`names` lists the
inputs; :data:`SMALL` is a handful the tests use at a few hundred particles.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

SCENES = ("dense", "gaps", "gas", "clusters", "twosize", "overlap", "molecule")
MODELS = ("ao", "di", "sun")
SAMPLES = ("low", "default")
LOW_SAMPLES = 4

#: Inputs small enough for the tests (baked at a few hundred particles in seconds).
SMALL = ("dense-di-low", "gaps-ao-low", "gas-sun-low", "twosize-di-low")


def names(scenes=SCENES, models=MODELS, samples=SAMPLES) -> list[str]:
    """Every input name ``scene-model-samples`` of the given axes."""
    return [f"{s}-{m}-{k}" for s in scenes for m in models for k in samples]


def _parse(name: str) -> tuple[str, str, str]:
    parts = name.split("-")
    if len(parts) != 3 or parts[0] not in SCENES or parts[1] not in MODELS \
            or parts[2] not in SAMPLES:
        raise ValueError(f"unknown suite input {name!r}: scene-model-samples with scene in "
                         f"{SCENES}, model in {MODELS}, samples in {SAMPLES}")
    return parts[0], parts[1], parts[2]


def _block_dims(n: int) -> tuple[int, int, int]:
    # a flat block, nx = ny = 2.5 nz, about n sites (the crack removes a few percent)
    nz = max(2, int(round((n * 1.06 / 6.25) ** (1 / 3))))
    nx = max(2, int(round(2.5 * nz)))
    return nx, nx, nz


def scene_frame(scene: str, n: int, seed: int = 0):
    """The seeded :class:`~luxel.scene.Frame` of ``scene`` with about ``n`` particles."""
    from ..scene import Frame, examples as ex

    if scene in ("dense", "gaps"):
        f = ex.cracked_block(*_block_dims(n), seed=seed)[0]
        if scene == "gaps":
            f = Frame(f.positions, 0.9, where=f"cracked_block r=0.9 seed={seed}")
        return f
    if scene == "gas":
        return ex.gas(n, 0.1, seed=seed)[0]
    if scene == "overlap":
        # as the bake suite's packing(radius=1.0, spacing=1.8, jitter=0.05): overlapping
        nx, ny, nz = _block_dims(n)
        g = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"),
                     axis=-1).reshape(-1, 3) * 1.8
        g = g - g.mean(axis=0) + np.random.default_rng(seed).uniform(-0.05, 0.05, g.shape)
        return Frame(g, 1.0, where=f"overlapping packing {nx}x{ny}x{nz} seed={seed}")
    if scene == "clusters":
        # clumps dense enough to occlude, as clusters() at its default density
        return ex.clusters(n, k=max(1, n // 8000), box=40.0 * n ** (1 / 3), seed=seed)[0]
    if scene == "twosize":
        rng = np.random.default_rng(seed)
        r = np.where(rng.random(n) < 0.5, 1.0, 0.3)
        side = np.cbrt((4 / 3) * math.pi * np.sum(r ** 3) / 0.15)
        p = rng.uniform(-side / 2, side / 2, size=(n, 3))
        return Frame(p, r, where=f"two sizes 1/0.3 n={n} seed={seed}")
    if scene == "molecule":
        return molecular_crystal(n)
    raise ValueError(f"unknown scene {scene!r}")


#: 1YJP's unit cell (its mmCIF ``_cell``: Angstrom, degrees) and its P 1 21 1 copy (-x, y + 1/2, -z).
CELL_1YJP = (21.937, 4.866, 23.477, 107.08)


def molecular_crystal(n: int):
    """About ``n`` atoms of the 1YJP crystal (:func:`luxel.scene.examples.molecule`, the
    66-atom asymmetric unit at van der Waals radii): the unit cell (PDB's standard frame: a
    along x, b along y, beta between a and c) holds the unit and its 2-fold screw copy
    (-x, y + 1/2, -z in fractional coordinates); cells are tiled and the whole units whose
    centroids lie nearest the centre kept until there are at least ``n`` atoms. No seed:
    the crystal is what it is. Molecules of neighbouring cells pack at contact distance,
    as in the real crystal; bonded atoms within one overlap deeply."""
    from ..scene import Frame, examples as ex

    f = ex.molecule()[0]
    x = np.asarray(f.positions, np.float64)
    r = np.asarray(f.radii, np.float64)
    a, b, c, beta = CELL_1YJP
    cb, sb = math.cos(math.radians(beta)), math.sin(math.radians(beta))
    m = np.array([[a, 0.0, c * cb], [0.0, b, 0.0], [0.0, 0.0, c * sb]])  # columns a, b, c
    frac = np.linalg.solve(m, x.T).T
    units = [frac, frac * np.array([-1.0, 1.0, -1.0]) + np.array([0.0, 0.5, 0.0])]
    cells = math.ceil(n / (2 * len(x))) * 2 + 8  # a margin for the cut to a ball
    # about as many cells along each axis per length (b is 4.5x shorter than a and c)
    k = max(1, math.ceil((cells * a * c / b**2) ** (1 / 3) * b / a))
    ny = max(1, math.ceil(cells / (k * k)))
    shifts = np.stack(np.meshgrid(np.arange(k), np.arange(ny), np.arange(k), indexing="ij"),
                      axis=-1).reshape(-1, 3).astype(np.float64)
    pos = np.concatenate([(u[None] + shifts[:, None]).reshape(-1, 3) for u in units]) @ m.T
    per = len(x)
    pos = pos.reshape(-1, per, 3)
    cent = pos.mean(axis=1)
    order = np.argsort(np.linalg.norm(cent - cent.mean(axis=0), axis=1), kind="stable")
    keep = order[:math.ceil(n / per)]
    p = pos[keep].reshape(-1, 3)
    return Frame((p - p.mean(axis=0)).astype(np.float32),
                 np.tile(r, len(keep)).astype(np.float32),
                 where=f"1YJP crystal, {len(keep)} asymmetric units")


def _model(model: str):
    from ..baking.models import AmbientOcclusion, DiffuseInterreflection, Sun

    if model == "ao":
        return AmbientOcclusion()
    if model == "di":
        return DiffuseInterreflection(bounces=3)
    return DiffuseInterreflection(bounces=3, sun=Sun((0.3, 0.2, 0.93), math.pi))


def textures(name: str, n: int, seed: int = 0, resolution: int = 16) -> np.ndarray:
    """(about n, res, res) float32: input ``name`` baked (seeded; same args, same bits)."""
    from ..baking import bake

    scene, model, samples = _parse(name)
    frame = scene_frame(scene, int(n), seed)
    k = LOW_SAMPLES if samples == "low" else None
    pre = 2 if (samples == "low" and model != "ao") else None
    out = bake(frame, _model(model), resolution=resolution, samples=k, seed=seed,
               progress=False, prepass_samples=pre)
    return np.asarray(out.textures, dtype=np.float32)


def cached(name: str, n: int, seed: int = 0, folder: str | Path = "bench/.cache/suite",
           resolution: int = 16) -> np.ndarray:
    """:func:`textures`, kept as ``folder/name-n-seed-res.npy`` (baked once)."""
    p = Path(folder) / f"{name}-{int(n)}-{seed}-{resolution}.npy"
    if p.exists():
        return np.load(p)
    t = textures(name, n, seed, resolution)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_suffix(".tmp.npy")
    np.save(tmp, t)
    tmp.replace(p)
    return t


def enlarge(t: np.ndarray, n: int, noise: float = 0.01, seed: int = 0) -> np.ndarray:
    """(n, res, res) float32 all-distinct textures drawn from ``t`` with N(0, noise)
    added per texel (clipped at 0), as issue 19 built its 0.5M inputs from a 20k bake.
    Streamed in blocks so memory stays n x res^2 float32."""
    rng = np.random.default_rng(seed)
    out = np.empty((int(n),) + t.shape[1:], dtype=np.float32)
    for s in range(0, int(n), 65536):
        e = min(int(n), s + 65536)
        pick = rng.integers(0, len(t), e - s)
        blk = t[pick] + rng.normal(0.0, noise, size=(e - s,) + t.shape[1:]).astype(np.float32)
        np.maximum(blk, 0.0, out=blk)
        out[s:e] = blk
    return out
