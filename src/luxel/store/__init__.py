"""The luxel store: a Zarr v3 directory store with the scene, raw PLTs and compressed
representations of every frame, with the parameters and versions that made them.

>>> import luxel.store as ls                                   # doctest: +SKIP
>>> st = ls.create("out.zarr", luxel.examples.gas(1000))       # doctest: +SKIP
>>> w = st.begin_bake(0, {"model": "ao", "samples": 49}, n=1000, res=16)  # doctest: +SKIP
>>> for k in w.pending():                                      # doctest: +SKIP
...     w.write_chunk(k, textures_of(*w.chunk_range(k)))
>>> w.finish()                                                 # doctest: +SKIP
>>> plts = ls.open("out.zarr").plts(0)     # luxel.PLTs: .textures, .params  # doctest: +SKIP

API
---
:func:`create` (path, scene) -> :class:`Store`; :func:`open` (path, mode) -> :class:`Store`;
:func:`for_file` (particle file, store path) -> the file's store, made or reopened;
``Store.scene`` (lazy), ``Store.n_frames``, ``Store.frame_n(k)``, ``Store.plts(k)`` ->
:class:`PLTs` (the type ``luxel.bake`` returns),
``Store.begin_bake(...)`` -> :class:`BakeWriter`, ``Store.write_rep`` / ``read_rep`` /
``reps``, ``Store.info()``. Every error is a :class:`StoreError` (a LuxelError and a
ValueError) naming the store path and frame. The layout is in ``docs/store.md``.
"""

from .._plts import PLTs
from ._bake import BakeWriter
from ._input import for_file
from ._schema import PLT_DTYPES, STORE_VERSION, StoreError
from ._store import Store, create, open

__all__ = ["BakeWriter", "PLTs", "PLT_DTYPES", "STORE_VERSION", "Store", "StoreError", "create",
           "for_file", "open"]


from .._lazy import lazy_submodules as _lazy_submodules  # noqa: E402

__getattr__ = _lazy_submodules(globals())
