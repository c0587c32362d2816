"""Texture compression (paper 4.2): cull black textures, vector quantisation, PCA.

Each function takes ``(N, res, res)`` float32 T values and returns a representation with
``decode() -> (N, res, res) float32``, ``nbytes`` (everything needed to decode),
``metrics`` (:class:`Metrics`, measured against the input), ``params`` and a
``to_arrays()`` / ``from_arrays()`` round trip for the store.

:func:`cull`   drop all-zero textures (lossless) -> :class:`Culled`
:func:`vq`     codebook + index by Ward PNN, ``method='exact'`` or ``'fast'`` -> :class:`VQ`
:func:`pca`    mean + K basis textures + float16/uint8 coefficients -> :class:`PCA`
:func:`compress_store`  compress a store's baked PLTs into representations stored beside
               them (``cull``, ``pca<K>``, ``pca<K>-f16``, ``vq<R>``); :func:`load_rep` reads
               one back as its object (see ``docs/compress.md`` for the layout)
:mod:`luxel.compress.synthetic`  seeded synthetic textures for tests and benchmarks

PSNR uses peak 1.0 (T = 1 is level 255 of 8-bit storage); ratios compare with raw uint8
storage (res^2 bytes per particle).
"""

from __future__ import annotations

from ._common import CompressError
from .culling import Culled, cull
from .metrics import Metrics
from .principal import PCA, pca
from .store import compress_store, load_rep, rep_name
from .quantization import VQ, vq

__all__ = ["CompressError", "Culled", "Metrics", "PCA", "VQ", "compress_store", "cull",
           "load_rep", "pca", "rep_name", "vq"]


from .._lazy import lazy_submodules as _lazy_submodules  # noqa: E402

__getattr__ = _lazy_submodules(globals())
