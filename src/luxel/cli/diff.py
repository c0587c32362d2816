"""``luxel diff A B [-o err.png]``: RMSE, PSNR and SSIM of two images over their foreground,
and a false-colour error image (see :mod:`luxel.rendering.comparison` for the definitions)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from ._util import floats


def add_parser(sub, common: argparse.ArgumentParser) -> None:
    p = sub.add_parser(
        "diff", parents=[common], help="compare two rendered images (RMSE, PSNR, SSIM)",
        description="Compare two linear images (.npy as written by `luxel render --npy`; an "
                    "8-bit sRGB .png is decoded to linear) over their foreground pixels: "
                    "RMSE and PSNR of the linear values clipped to [0, PEAK], SSIM of their "
                    "sRGB encoding. Prints one line (or JSON with --json); -o writes the "
                    "per-pixel error in false colour and prints its scale.")
    p.add_argument("a", metavar="A", help="first image (.npy linear float, or .png)")
    p.add_argument("b", metavar="B", help="second image, same size")
    p.add_argument("-o", "--output", default=None, help="false-colour error image (PNG)")
    p.add_argument("--mask-from", choices=["A", "B", "both"], default="both",
                   help="foreground: pixels not of the background colour in A, in B, or in "
                        "either (both, the default)")
    p.add_argument("--mask", default=None,
                   help="explicit foreground: .npy of (H, W) bools, or hits (int, -1 = background)")
    p.add_argument("--background", default="1,1,1",
                   help="R,G,B linear background colour (default 1,1,1, the renderer's)")
    p.add_argument("--peak", type=float, default=1.0,
                   help="values are clipped to [0, PEAK]; PSNR's peak (default 1)")
    p.add_argument("--scale", type=float, default=None, metavar="VMAX",
                   help="error at the top of the colormap (default: the largest error)")
    p.add_argument("--cmap", default="magma", help="matplotlib colormap of the error image")
    p.add_argument("--json", action="store_true", help="print one JSON object instead")


def _load(path: str):
    import numpy as np

    from ..errors import RenderError

    p = Path(path)
    if p.suffix.lower() == ".png":
        from PIL import Image

        from ..rendering.colors import srgb_to_linear

        with Image.open(p) as im:
            return srgb_to_linear(np.asarray(im.convert("RGB"), np.float64) / 255.0)
    try:
        return np.load(p, allow_pickle=False)
    except ValueError as exc:  # not a .npy file (or an object array)
        raise RenderError(f"{path}: not a .npy image ({exc})") from None


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from ..errors import RenderError
    from ..rendering.comparison import diff
    from ..rendering.image import write_png

    background = floats(args.background, 3, "--background")
    a, b = _load(args.a), _load(args.b)
    mask = None if args.mask is None else np.load(args.mask, allow_pickle=False)
    try:
        res = diff(a, b, mask, background=background, mask_from=args.mask_from, peak=args.peak)
        img = vmax = None
        if args.output:
            img, vmax = res.error_image(args.scale, args.cmap)
    except RenderError as exc:
        raise RenderError(f"{args.a} vs {args.b}: {exc}") from None
    if img is not None:
        write_png(args.output, img)
    if args.json:
        d = res.as_dict()
        d.update(a=args.a, b=args.b, psnr=None if math.isinf(res.psnr) else res.psnr)
        if img is not None:
            d.update(error_image=args.output, cmap=args.cmap, scale=[0.0, vmax])
        print(json.dumps(d))
    else:
        line = res.summary()
        if img is not None:
            line += (f"; {args.output}: {args.cmap} from 0 to {vmax:.4g} "
                     f"(per-pixel RMS error over RGB, linear)")
        print(line)
    return 0
