"""The ``luxel`` command: thin subcommands over the public API (no logic of its own).

Every subcommand takes ``--threads N`` and ``-q/-v``. Errors print one line
(``luxel: error: ...``) and exit with status 1 (2 for bad usage, 130 when interrupted);
``-v`` also prints the traceback.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
import traceback
from collections.abc import Sequence
from pathlib import Path

log = logging.getLogger("luxel")


class UsageError(Exception):
    """A command-line value that cannot be parsed."""


def _floats(text: str, n: int, what: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise UsageError(f"{what} must be {n} comma-separated numbers, got {text!r}") from None
    if len(vals) != n:
        raise UsageError(f"{what} must be {n} comma-separated numbers, got {text!r}")
    return vals


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise UsageError(f"--size must look like 1024x768, got {text!r}") from None
    return w, h


def _frame_range(text: str | None, n: int) -> list[int]:
    """'K', 'A:B' or 'A:B:S' (Python slice semantics, negative from the end) -> frame indices."""
    if text is None:
        return [0]
    try:
        if ":" in text:
            parts = [int(p) if p else None for p in text.split(":")]
            return list(range(n))[slice(*parts)]
        k = int(text)
    except ValueError:
        raise UsageError(f"--frames must be K or A:B[:STEP], got {text!r}") from None
    if not -n <= k < n:
        raise UsageError(f"frame {k} is out of range: the file has {n} frame(s)")
    return [k % n]


def _common() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(add_help=False)
    g = p.add_argument_group("common options")
    g.add_argument("--threads", type=int, default=None, metavar="N",
                   help="threads for the parallel kernels (default: all cores)")
    g.add_argument("-q", "--quiet", action="store_true", help="only errors; no progress bars")
    g.add_argument("-v", "--verbose", action="store_true", help="more messages; tracebacks on errors")
    return p


def _read_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--format", default=None, help="file format (default: from suffix and content)")
    p.add_argument("--radius", type=float, default=None,
                   help="radius for files without radii (default 1.0, with a warning)")


def _parser() -> argparse.ArgumentParser:
    common = _common()
    top = argparse.ArgumentParser(
        prog="luxel", description="Global illumination for interactive particle visualization.")
    top.add_argument("--version", action="version", version=_version())
    sub = top.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("info", parents=[common], help="describe a particle file",
                       description="Print particles, frames, bounds, radii and attributes of FILE.")
    p.add_argument("file")
    _read_options(p)
    p.add_argument("--frame", type=int, default=0, help="frame to describe (default 0)")

    p = sub.add_parser("render", parents=[common], help="render a particle file to PNG/npy",
                       description="Render FILE with a CPU ray caster. Without --eye the camera is "
                                   "fitted to the scene, looking along --view-dir.")
    p.add_argument("file")
    _read_options(p)
    p.add_argument("--shading", default="phong-shadows", choices=["phong", "phong-shadows"])
    p.add_argument("-o", "--output", default=None,
                   help="PNG path; with several frames a pattern like out/frame_%%04d.png "
                        "(default: FILE stem + .png)")
    p.add_argument("--npy", default=None, help="also write the linear float32 (H, W, 3) image")
    p.add_argument("--frames", "--frame", dest="frames", default=None,
                   help="frame K or range A:B[:STEP] (default 0)")
    p.add_argument("--size", default="1024x768", help="WxH in pixels (default 1024x768)")
    p.add_argument("--eye", default=None, help="X,Y,Z camera position")
    p.add_argument("--target", default=None, help="X,Y,Z point looked at (default: scene centre)")
    p.add_argument("--up", default="0,0,1", help="X,Y,Z up vector (default 0,0,1)")
    p.add_argument("--fov", type=float, default=30.0, help="vertical field of view, degrees")
    p.add_argument("--view-dir", default="-1,1.3,-0.9",
                   help="X,Y,Z viewing direction for the fitted camera")
    p.add_argument("--color", default=None, help="R,G,B linear colour for all particles")
    p.add_argument("--color-by", default=None, help="attribute name (or 'type') to colour by")
    p.add_argument("--cmap", default="viridis", help="matplotlib colormap for --color-by")
    p.add_argument("--range", dest="vrange", default=None, help="LO,HI of the colormap")
    p.add_argument("--light", default=None,
                   help="X,Y,Z direction towards the light, camera frame (right, up, back)")
    p.add_argument("--background", default="1,1,1", help="R,G,B linear background")
    p.add_argument("--aa", type=int, default=2, help="supersampling: AA x AA rays per pixel")
    p.add_argument("--exposure", type=float, default=1.0, help="PNG exposure multiplier")

    p = sub.add_parser("bake", parents=[common], help="bake luminance textures into a store",
                       description="Bake per-particle luminance textures (ambient occlusion or "
                                   "diffuse interreflection) of INPUT into the store OUT.zarr. "
                                   "Interrupt it at any point and run the same command again: it "
                                   "continues where it stopped, with the same result.")
    p.add_argument("input", help="particle file, or a luxel store to bake in place")
    _read_options(p)
    p.add_argument("-o", "--output", default=None, help="the store (.zarr) to create or resume")
    p.add_argument("--model", choices=["ao", "di"], default="ao",
                   help="ao: ambient occlusion; di: diffuse interreflection")
    p.add_argument("--bounces", type=int, default=3, help="di: diffuse bounces (default 3)")
    p.add_argument("--albedo", type=float, default=0.8, help="di: particle reflectance (0.8)")
    p.add_argument("--sky", type=float, default=1.0, help="di: sky radiance (default 1)")
    p.add_argument("--sun", default=None, metavar="X,Y,Z:E",
                   help="di: a directional light towards X,Y,Z with irradiance E")
    p.add_argument("--max-distance", type=float, default=None,
                   help="ao: ignore occluders farther than this")
    p.add_argument("--res", type=int, default=16, help="texels per side (default 16)")
    p.add_argument("--samples", type=int, default=None,
                   help="samples per texel (default: the model's, see docs/bake.md)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--frames", default=None, help="frame K or range A:B[:STEP] (default: all)")
    p.add_argument("--dtype", choices=["uint8", "float16"], default="uint8",
                   help="texel storage (default uint8, as the paper)")
    p.add_argument("--parametrization", choices=["latlong", "equal-area"], default="latlong")
    p.add_argument("--sampler", choices=["sobol", "random"], default="sobol")
    p.add_argument("--chunk-size", type=int, default=None, help="particles per chunk")
    p.add_argument("--force", action="store_true",
                   help="discard an existing bake made with other parameters")

    p = sub.add_parser("compress", parents=[common], help="compress a store's baked textures",
                       description="Compress the baked luminance textures of STORE into "
                                   "representations stored beside them: cull (all-black "
                                   "textures dropped, lossless), pca<K> (pca<K>-f16 with float16 "
                                   "coefficients) and vq<RATIO>. Running it again replaces a "
                                   "representation of the same name atomically.")
    p.add_argument("store", help="a luxel store (.zarr) with baked PLTs")
    p.add_argument("--pca", type=int, default=None, metavar="K",
                   help="PCA with K basis textures (the paper: 8)")
    p.add_argument("--pca-coefficients", choices=["uint8", "float16"], default="uint8",
                   help="PCA coefficient storage (default uint8: same PSNR, half the bytes)")
    p.add_argument("--vq", type=float, default=None, metavar="RATIO",
                   help="vector quantisation with RATIO textures per codeword (e.g. 4)")
    p.add_argument("--vq-method", choices=["fast", "exact"], default="fast",
                   help="fast: PNN in cells (default; for large N); exact: exact PNN, O(N^2)")
    p.add_argument("--no-cull", dest="cull", action="store_false",
                   help="do not write the cull representation")
    p.add_argument("--frames", default=None,
                   help="frame K or range A:B[:STEP] (default: every frame with PLTs)")

    p = sub.add_parser("demo", parents=[common], help="render the built-in example",
                       description="Render the built-in cracked block with Phong and Phong + "
                                   "shadows and say where the images are.")
    p.add_argument("-o", "--output", default="demo-output", help="output folder")
    return top


def _version() -> str:
    from . import __version__

    return f"luxel {__version__}"


def _setup(args: argparse.Namespace) -> None:
    level = logging.ERROR if args.quiet else (logging.INFO if args.verbose else logging.WARNING)
    logging.basicConfig(level=level, format="luxel: %(message)s", stream=sys.stderr)
    from .config import set_threads

    set_threads(args.threads)


def _progress(total: int, desc: str, quiet: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="frame", disable=quiet or total <= 1,
                file=sys.stderr, dynamic_ncols=True)


def cmd_info(args: argparse.Namespace) -> int:
    import numpy as np

    from .io import read

    if Path(args.file).is_dir() and (Path(args.file) / "zarr.json").exists():
        return _store_info(args)
    scene = read(args.file, format=args.format, radius=args.radius)
    k = _frame_range(str(args.frame), len(scene))[0]
    f = scene[k]
    lo, hi = f.bounds()
    out = [
        f"file        {args.file}",
        f"frames      {len(scene)}",
        f"frame       {k}",
        f"particles   {len(f)}",
        f"bounds      [{lo[0]:.6g}, {hi[0]:.6g}] x [{lo[1]:.6g}, {hi[1]:.6g}] x [{lo[2]:.6g}, {hi[2]:.6g}]",
        f"radii       {float(f.radii.min()):.6g} .. {float(f.radii.max()):.6g}",
        f"types       {len(f.type_names)}: " + ", ".join(
            f"{name} ({int(np.count_nonzero(f.types == t))})" for t, name in enumerate(f.type_names)),
    ]
    if f.box is not None:
        out.append(f"box         {f.box[0].tolist()} .. {f.box[1].tolist()}")
    if f.attributes:
        out.append("attributes  " + ", ".join(
            f"{name} {tuple(a.shape[1:]) or ''}{a.dtype}".replace("()", "")
            for name, a in f.attributes.items()))
    else:
        out.append("attributes  none")
    for key, value in scene.metadata.items():
        if isinstance(value, (list, tuple)) and len(value) > 6:
            value = f"[{value[0]}, {value[1]}, ..., {value[-1]}] ({len(value)} values)"
        out.append(f"{key:<11} {value}")
    print("\n".join(out))
    return 0


def _store_info(args: argparse.Namespace) -> int:
    from .store import open as open_store

    st = open_store(args.file)
    info = st.info()
    print(f"store       {st.path}")
    print(f"frames      {st.n_frames}")
    for k in range(st.n_frames):
        status = st.plt_status(k)
        if status is None:
            plt = "no PLTs"
        else:
            p = status["params"]
            # bake params are flat ({"model": "ao", ...}); older stores nested the model
            m = p.get("model") if isinstance(p.get("model"), dict) else p
            what = str(m.get("model", "?"))
            if m.get("model") == "di":
                what += f" bounces={m.get('bounces')} albedo={m.get('albedo')}"
            state = "complete" if status["chunks_done"] == status["n_chunks"] else \
                f"incomplete: {status['chunks_done']} of {status['n_chunks']} chunks"
            plt = (f"PLTs {what}, {status['res']}x{status['res']} {status['dtype']}, "
                   f"{p.get('samples')} samples, {state}")
        reps = info["frames"][k]["reps"]
        print(f"frame {k:<5} {st.frame_n(k)} particles; {plt}" + (f"; reps {', '.join(reps)}" if reps else ""))
        for name, rep in reps.items():
            print(f"  {name:<10} " + _rep_line(rep, status))
    if "bytes" in info:
        print(f"size        {info['bytes'] / 2**20:.1f} MiB")
    return 0


def _rep_line(rep: dict, status: dict | None) -> str:
    """One line about a stored representation: size, error, and whether it is stale."""
    m = rep.get("metrics") or {}
    p = rep.get("params") or {}
    try:
        text = (f"{float(m['bytes_per_particle']):.2f} B/particle, {float(m['ratio']):.1f}:1, "
                f"PSNR {float(m['psnr']):.2f} dB, max err {float(m['max_abs_error']):.3f}")
    except (KeyError, TypeError, ValueError):
        text = "no metrics"
    text += f", {rep.get('bytes', 0) / 2**10:.0f} KiB on disk"
    src = p.get("plts")
    if isinstance(src, dict) and (status is None or src.get("created") != status.get("created")):
        text += "; stale: the PLTs were re-baked since (run luxel compress again)"
    return text


def _camera_for(args: argparse.Namespace, frame, size):
    from .render import Camera

    w, h = size
    up = _floats(args.up, 3, "--up")
    if args.eye is None:
        cam = Camera.fit(frame, direction=_floats(args.view_dir, 3, "--view-dir"), up=up,
                         fov_y=args.fov, width=w, height=h)
        if args.target is not None:
            cam = cam.replace(target=_floats(args.target, 3, "--target"))
        return cam
    eye = _floats(args.eye, 3, "--eye")
    if args.target is None:
        lo, hi = frame.bounds()
        target = tuple(0.5 * (lo + hi))
    else:
        target = _floats(args.target, 3, "--target")
    return Camera(eye, target, up, args.fov, w, h)


def _output_paths(args: argparse.Namespace, frames: list[int]) -> list[Path]:
    out = args.output or (Path(args.file).stem + (".png" if len(frames) == 1 else "_%04d.png"))
    if len(frames) > 1:
        if "%" not in out:
            stem = Path(out)
            out = str(stem.with_name(stem.stem + "_%04d" + (stem.suffix or ".png")))
        try:
            return [Path(out % k) for k in frames]
        except (TypeError, ValueError):
            raise UsageError(f"-o {out!r}: the pattern needs one integer field like %04d") from None
    return [Path(out)]


def cmd_render(args: argparse.Namespace) -> int:
    from .io import read
    from .render import Phong, render, write_npy, write_png

    size = _size(args.size)
    scene = read(args.file, format=args.format, radius=args.radius)
    frames = _frame_range(args.frames, len(scene))
    if not frames:
        raise UsageError(f"--frames {args.frames} selects no frame (the file has {len(scene)})")
    if args.color is not None and args.color_by is not None:
        raise UsageError("give --color or --color-by, not both")
    colors = _floats(args.color, 3, "--color") if args.color else args.color_by
    vrange = _floats(args.vrange, 2, "--range") if args.vrange else None
    phong = Phong(light=_floats(args.light, 3, "--light")) if args.light else Phong()
    background = _floats(args.background, 3, "--background")
    paths = _output_paths(args, frames)
    npys = [None] * len(frames)
    if args.npy:
        npys = [Path(q) for q in ([args.npy % k for k in frames] if len(frames) > 1 and "%" in args.npy
                                   else [args.npy] * 1)]
        if len(npys) != len(frames):
            raise UsageError("with several frames --npy needs a pattern like out/frame_%04d.npy")
    camera = None
    t0 = time.perf_counter()
    with _progress(len(frames), "render", args.quiet) as bar:
        for k, png, npy in zip(frames, paths, npys):
            f = scene[k]
            if camera is None:  # one camera for the whole sequence, fitted on the first frame
                camera = _camera_for(args, f, size)
            img = render(f, camera, args.shading, colors, cmap=args.cmap, color_range=vrange,
                         phong=phong, background=background, supersample=args.aa)
            write_png(png, img, exposure=args.exposure)
            if npy is not None:
                write_npy(npy, img)
            bar.update(1)
    dt = time.perf_counter() - t0
    if not args.quiet:
        where = paths[0] if len(paths) == 1 else f"{paths[0]} .. {paths[-1]}"
        print(f"wrote {where} ({len(frames)} frame(s), {size[0]}x{size[1]}, {dt:.2f} s)")
    return 0


def _model(args: argparse.Namespace):
    from .bake import AmbientOcclusion, DiffuseInterreflection, Sun

    if args.model == "ao":
        if args.sun:
            raise UsageError("--sun needs --model di")
        return AmbientOcclusion(args.max_distance)
    if args.max_distance is not None:
        raise UsageError("--max-distance applies to --model ao")
    sun = None
    if args.sun:
        d, _, e = args.sun.partition(":")
        sun = Sun(_floats(d, 3, "--sun direction"), float(_floats(e, 1, "--sun irradiance")[0])
                  if e else 3.141592653589793)
    return DiffuseInterreflection(args.bounces, args.albedo, args.sky, sun)


def cmd_bake(args: argparse.Namespace) -> int:
    from .bake import CHUNK_SIZE, bake_to_store, prepare_store

    model = _model(args)
    opts = {} if args.radius is None else {"radius": args.radius}
    if args.format:
        opts["format"] = args.format
    st = prepare_store(args.input, args.output, opts)
    frames = None if args.frames is None else _frame_range(args.frames, st.n_frames)
    if frames is not None and not frames:
        raise UsageError(f"--frames {args.frames} selects no frame (the store has {st.n_frames})")
    res = bake_to_store(st, model, args.res, args.samples, args.seed, frames,
                        progress=not args.quiet, force=args.force, dtype=args.dtype,
                        chunk_size=args.chunk_size or CHUNK_SIZE,
                        parametrization=args.parametrization, sampler=args.sampler)
    if not args.quiet:
        rate = res["rays"] / res["seconds"] / 1e6 if res["seconds"] > 0 else 0.0
        print(f"baked {st.path}: frames {res['frames'][0]}..{res['frames'][-1]}, "
              f"{res['chunks_baked']} chunk(s) baked, {res['chunks_skipped']} already done, "
              f"{res['seconds']:.1f} s, {rate:.1f} Mrays/s")
    return 0


def cmd_compress(args: argparse.Namespace) -> int:
    from .compress import compress_store
    from .store import open as open_store

    if args.pca is None and args.vq is None and not args.cull:
        raise UsageError("nothing to do: give --pca K and/or --vq RATIO (or drop --no-cull)")
    st = open_store(args.store, mode="r+")
    frames = None if args.frames is None else _frame_range(args.frames, st.n_frames)
    if frames is not None and not frames:
        raise UsageError(f"--frames {args.frames} selects no frame (the store has {st.n_frames})")
    res = compress_store(st, frames, pca=args.pca, pca_coefficients=args.pca_coefficients,
                         vq=args.vq, vq_method=args.vq_method, cull=args.cull,
                         progress=not args.quiet)
    if args.quiet:
        return 0
    head = ["frame", "rep", "B/particle", "ratio", "PSNR dB", "max err", "encode s"]
    rows = [[str(r["frame"]), r["name"], f"{r['metrics']['bytes_per_particle']:.2f}",
             f"{r['metrics']['ratio']:.1f}", f"{float(r['metrics']['psnr']):.2f}",
             f"{r['metrics']['max_abs_error']:.3f}", f"{r['metrics']['encode_s']:.2f}"]
            for r in res["reps"]]
    widths = [max(len(h), *(len(row[i]) for row in rows)) for i, h in enumerate(head)]
    for line in [head] + rows:
        print("  ".join(c.ljust(w) if i < 2 else c.rjust(w)
                        for i, (c, w) in enumerate(zip(line, widths))).rstrip())
    fs = res["frames"]
    print(f"compressed {st.path}: {len(fs)} frame(s) ({fs[0]}..{fs[-1]}), "
          f"{len(res['reps'])} representation(s), {res['seconds']:.1f} s")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    from .render import Camera, render, write_png
    from .scene import examples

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


COMMANDS = {"info": cmd_info, "render": cmd_render, "bake": cmd_bake, "compress": cmd_compress,
            "demo": cmd_demo}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``luxel`` console script; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    from .errors import LuxelError

    try:
        _setup(args)
        return COMMANDS[args.command](args)
    except UsageError as exc:
        parser.exit(2, f"luxel {args.command}: error: {exc}\n")
    except (LuxelError, OSError) as exc:
        if args.verbose:
            traceback.print_exc()
        msg = str(exc) if isinstance(exc, LuxelError) else f"{exc.strerror or exc}: {exc.filename or ''}".rstrip(": ")
        print(f"luxel: error: {msg}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("luxel: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
