"""``luxel demo``: render the built-in cracked block with Phong and Phong + shadows."""

from __future__ import annotations

import argparse
import time
from pathlib import Path


def add_parser(sub, common: argparse.ArgumentParser) -> None:
    p = sub.add_parser("demo", parents=[common], help="render the built-in example",
                       description="Render the built-in cracked block with Phong and Phong + "
                                   "shadows and say where the images are.")
    p.add_argument("-o", "--output", default="demo-output", help="output folder")


def run(args: argparse.Namespace) -> int:
    from ..render import Camera, render, write_png
    from ..scene import examples

    out = Path(args.output)
    t0 = time.perf_counter()
    scene = examples.cracked_block(60, 60, 40, seed=0)
    cam = Camera.fit(scene, direction=(-1.0, 1.3, -0.9), width=1024, height=768)
    written = []
    for shading in ("phong", "phong-shadows"):
        img = render(scene, cam, shading, supersample=2)
        written.append(write_png(out / f"cracked_block_{shading}.png", img))
    img = render(scene, cam, "phong-shadows", colors="crack_distance", cmap="viridis",
                 color_range=(0, 30), supersample=2)
    written.append(write_png(out / "cracked_block_crack_distance.png", img))
    dt = time.perf_counter() - t0
    print(f"luxel demo: cracked block, {len(scene[0])} particles, rendered in {dt:.1f} s")
    for p in written:
        print(f"  {p.resolve()}")
    return 0
