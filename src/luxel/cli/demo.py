"""``luxel demo``: the whole pipeline on the built-in cracked block.

The viewer opens first, on the demo's store, with the diffuse-interreflection bake running
in the background and converging in it (Phong + shadows turning into a 2-sample preview of
the interreflection, then into the real bake chunk by chunk: luxel/view/preview.py); once
every kernel of the viewer is in, the demo writes its Phong and Phong + shadows images, and
once the bake is done its compression (PCA 8, VQ 4:1) and the PLT images. The viewer runs
until Ctrl-C; ``--no-view`` bakes in the foreground and stops after the images. Rerunning
resumes: a finished bake is not redone.
"""

from __future__ import annotations

import argparse
import threading
import time
from pathlib import Path

#: The demo's block for the bake: ~17,000 particles, a ~30 s diffuse bake on 2 cores.
DEMO_BLOCK = (30, 30, 20)
DEMO_SAMPLES = 16


def add_parser(sub, common: argparse.ArgumentParser) -> None:
    p = sub.add_parser("demo", parents=[common], help="run the whole pipeline on the built-in example",
                       description="Render the built-in cracked block with Phong and Phong + "
                                   "shadows, bake its diffuse interreflection into a store, "
                                   "compress it, render it with the textures and open the "
                                   "viewer.")
    p.add_argument("-o", "--output", default="demo-output", help="output folder")
    p.add_argument("--no-view", action="store_true",
                   help="stop after the images (do not start the viewer)")
    p.add_argument("--no-browser", action="store_true",
                   help="start the viewer's server but do not open a browser")


def run(args: argparse.Namespace) -> int:
    from ..scene import examples
    from ..store import create

    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    # The pipeline of the paper on a smaller block: bake, compress, render with textures.
    small = examples.cracked_block(*DEMO_BLOCK, seed=0)
    path = out / "cracked_block.zarr"
    if not path.exists():
        create(path, small)
    if args.no_view:
        _phong_images(out)
        _bake_foreground(path, args.quiet)
        _plt_images(path, out, args.quiet)
        return 0
    from ..store import open as open_store
    from ..view import serve
    from ..view.warmup import prestart

    # The viewer's kernels compile in two workers from now on (as `luxel view` does; on a
    # warm machine they find them cached and start nothing): Phong + shadows, and the PLT
    # kernels of the bake's 8-bit textures.
    workers = prestart(("u8",))
    # --force: the demo's own store; a bake left there by another luxel (other defaults) is
    # replaced, an identical one resumed or kept.
    srv = serve(open_store(path, mode="r+"), open_browser=not args.no_browser, block=False,
                bake="di", bake_options=("--samples", str(DEMO_SAMPLES), "--force"),
                warm_workers=workers)
    try:
        # The demo's own images once every kernel of the viewer is in (they use its fused
        # kernels: compiled here, beside the workers, they would hold this process's GIL
        # and take the cores from the viewer's first frames and the bake's first chunks).
        srv.warmup.ready.wait()
        _phong_images(out)
        if srv.bake is None or srv.bake.wait():
            _plt_images(path, out, args.quiet)
        else:
            errors = [f.get("error") for f in srv.bake.status()["frames"] if f.get("error")]
            print(f"luxel demo: the bake did not finish ({'; '.join(errors) or 'stopped'}); "
                  "no PLT images", flush=True)
        print("luxel demo: the viewer runs until Ctrl-C", flush=True)
        threading.Event().wait()
    except KeyboardInterrupt:
        pass
    finally:
        srv.stop()
    return 0


def _phong_images(out: Path) -> None:
    from ..rendering import Camera, render, write_png
    from ..scene import examples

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
    print(f"luxel demo: cracked block, {len(scene[0])} particles, rendered in "
          f"{time.perf_counter() - t0:.1f} s", flush=True)
    for p in written:
        print(f"  {p.resolve()}")


def _bake_foreground(path: Path, quiet: bool) -> None:
    from ..baking import DiffuseInterreflection, bake_to_store

    model = DiffuseInterreflection(bounces=3, albedo=0.8)
    bake_to_store(path, model, samples=DEMO_SAMPLES, progress=not quiet, force=True)


def _plt_images(path: Path, out: Path, quiet: bool) -> None:
    from ..compress import compress_store
    from ..rendering import Camera, render, write_png
    from ..store import open as open_store

    t1 = time.perf_counter()
    st = open_store(path)
    if not {"pca8", "vq4"} <= set(st.reps(0)):
        compress_store(path, pca=8, vq=4, progress=not quiet)
    st = open_store(path)
    f = st.scene[0]
    cam = Camera.fit(f, direction=(-1.0, 1.3, -0.9), width=1024, height=768)
    pngs = []
    for rep in ("raw", "vq4", "pca8"):
        pngs.append(write_png(out / f"cracked_block_plt_{rep}.png",
                              render(st, cam, "plt", plts=rep, supersample=2)))
    pp = st.plts(0).params
    smp = (f"{pp['prepass_samples']} + {pp['samples']}" if pp.get("prepass_samples")
           else str(pp["samples"]))
    print(f"luxel demo: {len(f)} particles baked (diffuse interreflection, 3 bounces, "
          f"{pp.get('estimator', 'path')}, {smp} samples per texel), compressed and rendered in "
          f"{time.perf_counter() - t1:.1f} s; store {path.resolve()}", flush=True)
    for p in pngs:
        print(f"  {p.resolve()}")
