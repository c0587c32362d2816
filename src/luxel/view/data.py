"""What the viewer serves: a store (or an in-memory scene) as compact binary arrays.

A :class:`Source` wraps a :class:`luxel.store.Store` or a :class:`luxel.Scene` and hands out
little-endian byte strings that the browser uploads to WebGL as they are:

==================  =========================================================================
array               bytes
==================  =========================================================================
``positions``       (N, 3) float32
``radii``           (N,) float32
``values/<name>``   (N,) float32 colour values (``type`` = type index; vectors -> length)
``tex/<rep>/tile``  (N,) uint32 tile of each particle in the atlas, ``0xFFFFFFFF`` = black
``tex/<rep>/layer`` one layer of the padded texture atlas (uint8 codes or float16)
``tex/<rep>/coef``  (N, K4) PCA coefficients, K4 = K rounded up to 4 (uint8 or float16; zero-padded)
==================  =========================================================================

Textures travel in the form the store keeps them: raw PLTs as 8-bit codes (or float16),
``cull`` likewise, VQ as its codebook (one tile per codeword) plus the per-particle index,
PCA as the mean and basis (tiles ``0..K``) plus the coefficients. The shader reconstructs
PCA (``T = mean + sum_k c_k basis_k``); because that is linear, bilinear filtering of the
mean and basis tiles equals bilinear filtering of the reconstruction.

**Padded tiles.** Every ``res x res`` texture becomes a ``(res + 2) x (res + 2)`` tile whose
border repeats the opposite column (azimuth wraps) and the same row (polar angle clamps), so
hardware bilinear filtering at any lookup coordinate in ``[0, res]`` gives exactly the
CPU renderer's "wrap in phi, clamp in theta" bilinear lookup, with no seams.
"""

from __future__ import annotations

import hashlib
import json
import threading
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import LuxelError, ViewError
from ..scene import Frame, Scene

#: Largest atlas layer edge a client may ask for (texels); WebGL2 guarantees 2048.
MAX_LAYER_EDGE = 16384
#: Tile index of a black (culled) particle.
BLACK_TILE = 0xFFFFFFFF
#: Tile index of a particle whose texture a bake in progress has not reached (Phong-lit).
PENDING_TILE = 0xFFFFFFFE
#: Largest PCA K the shader reconstructs (four vec4 attributes per particle).
MAX_PCA_K = 16




@dataclass(frozen=True)
class Textures:
    """Textures of one frame in one representation, ready to be cut into atlas layers.

    ``tiles`` (M, res, res) uint8 codes or float16; ``tile`` (N,) uint32 per particle;
    ``coef`` (N, K) for PCA, else None. ``value = code * scale`` for uint8 tiles.
    """

    kind: str            # "atlas" (raw, cull, vq) or "pca"
    res: int
    parametrization: str
    tiles: np.ndarray
    tile: np.ndarray
    scale: float
    coef: np.ndarray | None = None
    lo: np.ndarray | None = None
    hi: np.ndarray | None = None
    #: a bake in progress: (chunks done, chunks, chunk size[, state]); particles not done
    #: have tile PENDING_TILE; ``state``: a digit per chunk, 0 pending, 1 preview (a
    #: texture that the real bake's will replace), 2 baked
    partial: tuple | None = None

    def meta(self) -> dict[str, Any]:
        """JSON description for the client."""
        d: dict[str, Any] = {"kind": self.kind, "res": self.res,
                             "parametrization": self.parametrization,
                             "tiles": int(len(self.tiles)),
                             "format": "u8" if self.tiles.dtype == np.uint8 else "f16",
                             "scale": self.scale}
        if self.partial is not None:
            d["partial"] = {"chunks_done": self.partial[0], "n_chunks": self.partial[1],
                            "chunk_size": self.partial[2]}
            if len(self.partial) > 3:
                d["partial"]["state"] = self.partial[3]
        if self.coef is not None:
            d["k"] = int(len(self.tiles) - 1)
            d["stride"] = int(self.coef.shape[1])
            d["coef_format"] = "u8" if self.coef.dtype == np.uint8 else "f16"
            if self.lo is not None:
                d["lo"] = [float(x) for x in self.lo]
                d["hi"] = [float(x) for x in self.hi]
        return d

    def layer(self, index: int, tiles_x: int, tiles_y: int) -> np.ndarray:
        """Atlas layer ``index`` for a layout of ``tiles_x`` x ``tiles_y`` tiles per layer.

        Returns a (rows * (res + 2), tiles_x * (res + 2)) array holding tiles
        ``index * tiles_x * tiles_y ...``, row-major; ``rows`` is the number of tile rows
        actually used (the last layer may be short), so no empty rows travel.
        """
        per = tiles_x * tiles_y
        m = len(self.tiles)
        start = index * per
        if index < 0 or start >= max(m, 1) or (m == 0 and index > 0):
            raise ViewError(f"atlas layer {index} out of range ({layers(m, per)} layers)", 404)
        chunk = self.tiles[start:start + per]
        return pad_tiles_to_layer(chunk, tiles_x)


def layers(m: int, per_layer: int) -> int:
    """Number of atlas layers for ``m`` tiles at ``per_layer`` tiles each (at least 1)."""
    return max(1, -(-m // per_layer))


def pad_tiles(tiles: np.ndarray) -> np.ndarray:
    """(M, r, r) -> (M, r + 2, r + 2): border columns wrap (azimuth), border rows clamp (polar)."""
    t = np.concatenate([tiles[:, :, -1:], tiles, tiles[:, :, :1]], axis=2)
    return np.concatenate([t[:, :1], t, t[:, -1:]], axis=1)


def pad_tiles_to_layer(tiles: np.ndarray, tiles_x: int) -> np.ndarray:
    """Padded tiles arranged row-major, ``tiles_x`` per row, as one 2-D layer image."""
    m, r = len(tiles), tiles.shape[-1]
    p = r + 2
    rows = max(1, -(-m // tiles_x))
    out = np.zeros((rows, tiles_x, p, p), dtype=tiles.dtype)
    out.reshape(rows * tiles_x, p, p)[:m] = pad_tiles(tiles)
    return np.ascontiguousarray(out.transpose(0, 2, 1, 3).reshape(rows * p, tiles_x * p))


def _codes_u8(t: np.ndarray, factor: float) -> np.ndarray:
    """Float T values on the grid ``code * factor`` back to their uint8 codes (exact)."""
    return np.clip(np.rint(t.astype(np.float64) / factor), 0, 255).astype(np.uint8)


def _scalar_values(frame: Frame, name: str) -> np.ndarray:
    from ..rendering.colors import scalar_values

    try:
        return scalar_values(frame, name)
    except LuxelError as exc:
        raise ViewError(str(exc), 404) from None


class Source:
    """A store or a scene, served to the viewer; thread-safe, with a small LRU of frames.

    Parameters
    ----------
    data : path to a store, a :class:`luxel.store.Store`, or a :class:`luxel.Scene`/Frame
    cache : frames kept decoded in memory (texture sets: two)
    """

    def __init__(self, data: Any, cache: int = 4) -> None:
        from ..store import Store
        from ..store import open as open_store

        self.store: Store | None = None
        if isinstance(data, Frame):
            data = Scene(data)
        if isinstance(data, Scene):
            self.scene = data
            self.name = data.source or "scene"
        else:
            self.store = data if isinstance(data, Store) else open_store(data, mode="r")
            self.scene = self.store.scene
            self.name = Path(self.store.path).name
        self._lock = threading.Lock()
        # Frames and texture sets in separate LRUs: one raw texture set of 1M particles is
        # 256 MB, so at most two are kept (the current one and the one being switched to).
        self._caches: dict[str, tuple[OrderedDict[tuple, Any], int]] = {
            "frame": (OrderedDict(), max(1, int(cache))), "tex": (OrderedDict(), 2)}

    # -- frames ---------------------------------------------------------------------------
    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return len(self.scene)

    def check_frame(self, k: int) -> int:
        """``k`` if it is a frame index, else ViewError (404)."""
        if not 0 <= k < self.n_frames:
            raise ViewError(f"frame {k} out of range (the data has {self.n_frames})", 404)
        return k

    def _cached(self, key: tuple, make):
        cache, size = self._caches[key[0]]
        with self._lock:
            if key in cache:
                cache.move_to_end(key)
                return cache[key]
        value = make()
        with self._lock:
            cache[key] = value
            cache.move_to_end(key)
            while len(cache) > size:
                cache.popitem(last=False)
        return value

    def frame(self, k: int) -> Frame:
        """Frame ``k`` (read once, kept in the LRU)."""
        self.check_frame(k)
        return self._cached(("frame", k), lambda: self.scene[k])

    def reps(self, k: int) -> list[str]:
        """Texture representations of frame ``k`` the viewer can show: ``raw`` first."""
        if self.store is None:
            return []
        from .live import bake_status

        st = bake_status(self.store, k)  # the preview's before the real bake begins
        out = []
        if st is not None and not st.get("complete"):
            return ["raw"]  # a bake in progress: its finished chunks, the rest Phong-lit
        if st is not None and st.get("complete"):
            out.append("raw")
            for name in self.store.reps(k):
                params = self._rep_attrs(k, name).get("params", {})
                if params.get("kind") not in ("cull", "vq", "pca"):
                    continue
                if params.get("kind") == "pca" and int(params.get("k", 0)) > MAX_PCA_K:
                    continue
                out.append(name)
        return out

    def version(self, k: int | None = None) -> str:
        """A short token that changes when frame ``k``'s data (or any frame's) is re-written."""
        parts: list[Any] = [self.name, self.n_frames]
        if self.store is not None:
            # A store re-created under the same path must not be served from browser caches.
            parts.append(self.store.attrs.get("created"))
            ks = range(self.n_frames) if k is None else [k]
            for j in ks:
                st = self.store.plt_status(j)
                parts.append(None if st is None else (st.get("created"), st.get("finished"),
                                                      st.get("bake_id"), st.get("chunks_done")))
                if st is None or not st.get("complete"):
                    from .preview import stamp

                    parts.append(stamp(self.store, j))  # a preview's chunks (live.py)
                for name in self.store.reps(j):
                    parts.append((name, self._rep_created(j, name)))
        else:
            parts.append(id(self.scene))
        return hashlib.sha1(json.dumps(parts, default=str).encode()).hexdigest()[:16]

    def _rep_attrs(self, k: int, name: str) -> dict[str, Any]:
        """The attributes of representation ``name`` (docs/store.md), without its arrays."""
        import zarr

        try:
            return dict(zarr.open_group(self.store.frame_dir(k) / "reps" / name, mode="r",
                                        zarr_format=3).attrs)
        except (OSError, ValueError, KeyError, LookupError):
            return {}

    def _rep_created(self, k: int, name: str) -> str:
        return str(self._rep_attrs(k, name).get("created", ""))

    # -- description ----------------------------------------------------------------------
    def info(self) -> dict[str, Any]:
        """JSON description: frames, counts, bounds, types, attributes, representations."""
        from ..rendering.colors import DEFAULT_SRGB, srgb_to_linear, type_palette

        f0 = self.frame(0)
        lo, hi = f0.bounds()
        centre = 0.5 * (lo + hi)
        radius = float(np.max(np.linalg.norm(f0.positions.astype(np.float64) - centre, axis=1)
                              + f0.radii)) if len(f0) else 1.0
        frames = []
        for k in range(self.n_frames):
            n = self.store.frame_n(k) if self.store is not None else len(self.scene[k])
            d: dict[str, Any] = {"n": int(n), "reps": self.reps(k)}
            if d["reps"]:
                from .live import bake_status

                st = bake_status(self.store, k)
                d["complete"] = bool(st["complete"])
                d["res"] = int(st["res"])
                d["parametrization"] = str(st["params"].get("parametrization", "latlong"))
                d["model"] = st["params"].get("model")
            frames.append(d)
        attrs = []
        for name, a in f0.attributes.items():
            a = np.asarray(a)
            if a.dtype.kind in "biuf" and a.ndim in (1, 2):
                attrs.append(name)
        return {
            "name": self.name,
            "n_frames": self.n_frames,
            "frames": frames,
            "bounds": [lo.tolist(), hi.tolist()],
            "centre": centre.tolist(),
            "radius": radius,
            "type_names": list(f0.type_names),
            "type_colors": type_palette(max(1, len(f0.type_names))).tolist(),
            "default_color": srgb_to_linear(DEFAULT_SRGB).tolist(),
            "attributes": attrs,
            "version": self.version(),
        }

    # -- arrays ---------------------------------------------------------------------------
    def array(self, k: int, name: str) -> tuple[bytes, dict[str, str]]:
        """(bytes, extra headers) of a per-particle array of frame ``k``."""
        f = self.frame(k)
        if name == "positions":
            return np.ascontiguousarray(f.positions, "<f4").tobytes(), {}
        if name == "radii":
            return np.ascontiguousarray(f.radii, "<f4").tobytes(), {}
        if name.startswith("values/"):
            v = _scalar_values(f, name[len("values/"):])
            fin = np.isfinite(v)
            lo, hi = (float(v[fin].min()), float(v[fin].max())) if fin.any() else (0.0, 1.0)
            return v.astype("<f4").tobytes(), {"X-Luxel-Range": f"{lo!r},{hi!r}"}
        raise ViewError(f"no array {name!r}", 404)

    def textures(self, k: int, rep: str) -> Textures:
        """The textures of frame ``k`` in representation ``rep`` (LRU-cached)."""
        self.check_frame(k)
        if rep not in self.reps(k):
            raise ViewError(f"frame {k} has no texture representation {rep!r} "
                            f"(available: {', '.join(self.reps(k)) or 'none'})", 404)
        if rep == "raw":
            from .live import partial_textures

            pt = partial_textures(self.store, k)
            if pt is not None:  # a bake in progress (cached there by its done chunks)
                return self._partial(pt)
        return self._cached(("tex", k, rep), lambda: self._load_textures(k, rep))

    def _partial(self, pt) -> Textures:
        st = pt.status
        n = len(pt.codes)
        tile = np.where(pt.done, np.arange(n, dtype=np.uint32), np.uint32(PENDING_TILE))
        u8 = pt.codes.dtype == np.uint8
        cs = int(st["chunk_size"])
        done = int(np.count_nonzero(pt.state == 2))  # chunks of the real bake
        return Textures("atlas", int(st["res"]), str(st["params"].get("parametrization", "latlong")),
                        pt.codes if u8 else pt.codes.astype(np.float16), tile.astype(np.uint32),
                        pt.factor if u8 else 1.0,
                        partial=(done, int(st["n_chunks"]), cs, "".join(map(str, pt.state))))

    def _load_textures(self, k: int, rep: str) -> Textures:
        from ..compress.store import load_rep

        st = self.store.plt_status(k)
        res = int(st["res"])
        param = str(st["params"].get("parametrization", "latlong"))
        u8 = st["dtype"] == "uint8"
        factor = float(st["scale"]) / 255.0
        n = int(st["n"])
        if rep == "raw":
            # The stored codes as they are (a quarter of the float32 memory: 256 MB at 1M).
            tiles = self.store.plts(k, decode=False).textures
            return Textures("atlas", res, param, tiles, np.arange(n, dtype=np.uint32),
                            factor if u8 else 1.0)
        obj = load_rep(self.store, k, rep)
        kind = type(obj).__name__
        if kind == "Culled":
            tile = np.full(n, BLACK_TILE, np.uint32)
            tile[obj.mask] = np.arange(int(obj.mask.sum()), dtype=np.uint32)
            with np.errstate(under="ignore"):  # below float16's range: 0, as the store keeps it
                tiles = _codes_u8(obj.textures, factor) if u8 else obj.textures.astype(np.float16)
            return Textures("atlas", res, param, tiles, tile, factor if u8 else 1.0)
        if kind == "VQ":
            if obj.scale is not None:
                tiles, scale = np.asarray(obj.codebook, np.uint8), float(obj.scale)
            else:
                tiles, scale = obj.codebook.astype(np.float16), 1.0
            tile = obj.index.astype(np.uint32)
            if obj.zero_code:
                tile[tile == 0] = BLACK_TILE
            return Textures("atlas", res, param, tiles, tile, scale)
        if kind == "PCA":
            # Mean and basis as float16 tiles: their values are O(1) and the shader sums at
            # most 17 of them, so the 11-bit mantissa costs < 1e-3 in T.
            tiles = np.concatenate([obj.mean[None], obj.basis]).astype(np.float16)
            tile = np.full(n, BLACK_TILE, np.uint32)
            tile[obj.mask] = 0
            # Rows padded to a multiple of 4: the shader reads them as vec4 attributes.
            coef = np.zeros((n, -(-obj.k // 4) * 4), obj.coefficients.dtype)
            coef[obj.mask, :obj.k] = obj.coefficients
            return Textures("pca", res, param, tiles, tile, 1.0, coef,
                            None if obj.lo is None else np.asarray(obj.lo, np.float32),
                            None if obj.hi is None else np.asarray(obj.hi, np.float32))
        raise ViewError(f"representation {rep!r} has unknown kind {kind}", 404)


def colormap_lut(name: str) -> np.ndarray:
    """(L, 3) float32 linear RGB: the L entries of ``resolve_colors``' colormap (L = cmap.N).

    matplotlib maps x in [0, 1] to entry ``min(floor(x * L), L - 1)``, so a nearest lookup
    of this table in the shader gives the CPU renderer's colours exactly.
    """
    import matplotlib

    from ..rendering.colors import srgb_to_linear

    try:
        cm = matplotlib.colormaps[name]
    except KeyError:
        raise ViewError(f"unknown colormap {name!r}", 404) from None
    return srgb_to_linear(cm(np.arange(cm.N))[:, :3]).astype(np.float32)


#: Colormaps offered in the viewer's menu (any matplotlib name works in the URL).
COLORMAPS = ("viridis", "magma", "plasma", "inferno", "cividis", "turbo", "coolwarm", "RdBu_r",
             "gray")
