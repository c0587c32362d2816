"""The one type of baked textures, wherever they come from: :class:`PLTs`.

``luxel.bake`` returns one (every baked frame), ``Store.plts(k)`` returns one (one frame,
with the completion mask of an incomplete bake when asked for), and the compressed
representations give one from ``.plts()`` (decoded). A shared helper, not part of a stage:
the bake, the store and compress all make them, and numpy is all it needs.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import BakeError

__all__ = ["PLTs"]


@dataclass(frozen=True)
class PLTs:
    """Baked textures with the parameters that made them.

    Attributes
    ----------
    textures : (N, res, res) float32 values of T for one frame, or a list of those (one per
        baked frame, N may differ) when several frames were baked in memory. From
        ``Store.plts(k, decode=False)``: the stored encoding (uint8 codes, T = code *
        ``scale`` / 255, or float16 T values).
    params : the bake's parameters (model, resolution, samples, seed, parametrization,
        sampler, estimator, ...; :meth:`luxel.baking.Recipe.params`); from a compressed
        representation, those of the bake it was made from
    frames : the scene frame indices of ``textures``
    done : (N,) bool, which particles' textures are finished: only from
        ``Store.plts(k, allow_incomplete=True)`` (textures of unfinished ones are zero);
        None when every texture is finished
    scale : T per uint8 code / 255 when ``textures`` are stored uint8 codes
        (``decode=False``), else None
    """

    textures: np.ndarray | list[np.ndarray]
    params: dict[str, Any]
    frames: tuple[int, ...] = field(default=(0,))
    done: np.ndarray | None = None
    scale: float | None = None

    def frame(self, k: int) -> np.ndarray:
        """(N, res, res) textures of scene frame ``k``."""
        if k not in self.frames:
            raise BakeError(f"frame {k} was not baked (baked: {list(self.frames)})")
        if isinstance(self.textures, list):
            return self.textures[self.frames.index(k)]
        return self.textures

    @property
    def complete(self) -> bool:
        """Whether every texture is finished (see ``done``)."""
        return self.done is None or bool(np.all(self.done))

    # The 0.2 form of Store.plts() was a tuple (textures, params[, done]); unpacking and
    # indexing it keep working until 0.4, with a DeprecationWarning.
    def _legacy(self) -> tuple:
        warnings.warn("Store.plts() returns a luxel PLTs object since 0.3: use .textures, "
                      ".params and .done rather than unpacking or indexing it (until 0.4)",
                      DeprecationWarning, stacklevel=3)
        return ((self.textures, self.params) if self.done is None
                else (self.textures, self.params, self.done))

    def __iter__(self):
        return iter(self._legacy())

    def __getitem__(self, i: int):
        return self._legacy()[i]
