"""The store of a particle file: made from the file, or the one made from it before."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import BakeError


def for_file(input_path: str | os.PathLike[str], output: str | os.PathLike[str],
             read_options: dict | None = None, scene=None):
    """The store at ``output`` for the particle file ``input_path``, opened "r+": created from
    the file if ``output`` does not exist (or is an empty folder), else the existing store,
    which must hold the same scene (frame count, particle counts and the first frame's
    positions) — else BakeError naming both, and nothing already baked is touched.

    ``read_options``: keywords of :func:`luxel.read` (``format``, ``radius``, ``topology``).
    ``scene``: the file already read with them (a :class:`~luxel.scene.Scene`; then the
    file is not read again).
    """
    from ..io import read
    from ._store import create
    from ._store import open as open_store

    src, out = Path(input_path), Path(output)
    if scene is None:
        scene = read(src, **(read_options or {}))
    if out.exists() and any(out.iterdir()) if out.is_dir() else out.exists():
        st = open_store(out, mode="r+")
        if st.n_frames != len(scene):
            raise BakeError(f"{out} holds {st.n_frames} frame(s) but {src} has {len(scene)}: "
                            "it was made from another input; choose another output")
        f0 = scene[0]
        if st.frame_n(0) != len(f0) or not np.array_equal(st.scene[0].positions, f0.positions):
            raise BakeError(f"{out} holds another scene than {src} (frame 0 differs); "
                            "choose another output")
        return st
    return create(out, scene)
