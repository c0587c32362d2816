"""Regenerate the golden images under tests/golden/ — run ``make golden`` and review the diff.

Each case is (name, scene factory, camera, render options). The images are small 8-bit sRGB
PNGs; tests/test_render_golden.py compares fresh renders against them over the
foreground pixels with a tolerance.
"""

from __future__ import annotations

from pathlib import Path

import luxel
from luxel.scene import examples

GOLDEN = Path(__file__).parent / "golden"


def cases():
    """[(name, frame, camera, render kwargs)]."""
    cube = examples.cube4_inserted(3, seed=1)
    block = examples.cracked_block(16, 16, 10, seed=2)
    gas = examples.gas(400, 0.12, seed=4, polydispersity=0.3)
    return [
        ("cube4_inserted3_phong", cube, luxel.Camera.fit(cube, width=96, height=72),
         dict(shading="phong")),
        ("cube4_inserted3_phong-shadows", cube, luxel.Camera.fit(cube, width=96, height=72),
         dict(shading="phong-shadows")),
        ("cracked_block_phong-shadows", block,
         luxel.Camera.fit(block, direction=(-1, 1.3, -0.9), width=128, height=96),
         dict(shading="phong-shadows", supersample=2)),
        ("gas_types_phong", gas, luxel.Camera.fit(gas, direction=(0.2, 1, -0.4), width=96, height=96),
         dict(shading="phong", colors="type")),
        ("gas_speed_phong-shadows", gas,
         luxel.Camera.fit(gas, direction=(0.2, 1, -0.4), width=96, height=96),
         dict(shading="phong-shadows", colors="speed", cmap="magma", color_range=(0, 3))),
    ]


def main() -> None:
    GOLDEN.mkdir(exist_ok=True)
    for name, scene, cam, kw in cases():
        img = luxel.render(scene, cam, **kw)
        luxel.write_png(GOLDEN / f"{name}.png", img)
        print(f"wrote {GOLDEN / name}.png")


if __name__ == "__main__":
    main()
