"""Array aliases and the shape/dtype conventions used throughout luxel.

=================  ===========  ==========================================================
name               dtype        shape and meaning
=================  ===========  ==========================================================
``Positions``      float32      (N, 3) particle centres, world units, C-contiguous
``Radii``          float32      (N,) sphere radii, world units, > 0
``Types``          int32        (N,) type index into ``Frame.type_names``
``Colors``         float32      (N, 3) linear RGB in [0, 1] (not sRGB-encoded)
``Image``          float32      (H, W, 3) linear RGB; pixel (0, 0) is the top-left
``HitBuffer``      int32        (H, W) index of the particle seen at each pixel, -1 = none
``Textures``       float32      (N, res, res) PLT values T = E / (pi * L_sky)
=================  ===========  ==========================================================

World space is right-handed with z up.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

Positions = npt.NDArray[np.float32]
Radii = npt.NDArray[np.float32]
Types = npt.NDArray[np.int32]
Colors = npt.NDArray[np.float32]
Image = npt.NDArray[np.float32]
HitBuffer = npt.NDArray[np.int32]
Textures = npt.NDArray[np.float32]
FloatArray = npt.NDArray[np.floating]
