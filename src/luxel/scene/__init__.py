"""Scenes: validated, immutable particle data (one or more frames), and seeded examples.

>>> from luxel.scene import Scene, Frame, examples
>>> scene = examples.cube4()
>>> len(scene), len(scene[0])
(1, 64)
"""

from . import examples
from ._scene import Frame, Scene

__all__ = ["Frame", "Scene", "examples"]


from .._lazy import lazy_submodules as _lazy_submodules  # noqa: E402

__getattr__ = _lazy_submodules(globals())
