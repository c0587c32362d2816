"""``luxel render FILE|STORE``: images, image sequences, movies and frame-rate benchmarks.

The command only wires options to the public API: :func:`luxel.rendering.render` for the
images, :mod:`luxel.rendering.camera_path` for keyframed cameras and
:mod:`luxel.rendering.series` for prefetching, movies and camera checks. Every check that can
fail (options, frames, textures, cameras) runs before the first file is written.
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from ._util import (UsageError, floats, frame_range, interrupted, is_store, model_from_args,
                    model_options, progress, read_kwargs, read_options, size)

log = logging.getLogger("luxel")

SHADINGS = ("phong", "phong-shadows", "plt", "reference-ao", "reference-di")
REFERENCE = ("reference-ao", "reference-di")
#: Images of an orbit when --orbit is given without N around a single frame (the paper's).
ORBIT_DEFAULT = 100


def add_parser(sub, common: argparse.ArgumentParser) -> None:
    p = sub.add_parser(
        "render", parents=[common], help="render a particle file or store to PNG/npy/movie",
        description="Render INPUT (a particle file, or a luxel store) with the CPU ray caster. "
                    "Without --eye the camera is fitted to the first frame rendered, looking "
                    "along --view-dir, and stays fixed for a sequence. PNGs are "
                    "sRGB(clip(EXPOSURE x linear)), 8 bit; --npy writes the linear float32 "
                    "image. See docs/render.md.")
    p.add_argument("file", metavar="INPUT", help="particle file, or a luxel store (.zarr)")
    read_options(p)
    g = p.add_argument_group("shading")
    g.add_argument("--shading", default="phong-shadows", choices=SHADINGS,
                   help="phong, phong-shadows (default), plt (a store's textures), "
                        "reference-ao / reference-di (per-pixel Monte Carlo, slow)")
    g.add_argument("--plt", default=None, metavar="REP",
                   help="plt: raw (default), cull, vq, pca (the store's only one of that kind) "
                        "or a representation name such as vq4, pca8")
    g.add_argument("--samples", type=int, default=None,
                   help="reference: samples per pixel (default: the renderer's)")
    g.add_argument("--seed", type=int, default=None, help="reference: random seed (default 0)")
    g.add_argument("--time-budget", type=float, default=None, metavar="SECONDS",
                   help="reference: stop after the pass that exceeds SECONDS (per image)")
    model_options(g, defaults=False)
    g = p.add_argument_group("output")
    g.add_argument("-o", "--output", default=None,
                   help="PNG path; for several images a pattern like out/frame_%%04d.png "
                        "(default: INPUT stem + .png; none with --movie alone)")
    g.add_argument("--npy", default=None, help="also write the linear float32 (H, W, 3) image "
                                              "(a pattern for several images)")
    g.add_argument("--movie", default=None, metavar="OUT.mp4",
                   help="write the images as an H.264 movie (whole or not at all)")
    g.add_argument("--fps", type=float, default=None,
                   help="movie frames per second (default 30; also converts keyframe \"t\")")
    g.add_argument("--crf", type=int, default=18, help="movie quality, x264 CRF (default 18)")
    g.add_argument("--exposure", type=float, default=1.0,
                   help="multiply the linear image before clipping and sRGB encoding")
    g.add_argument("--bench", action="store_true",
                   help="with --orbit N: time N images, print one JSON line, write nothing")
    g = p.add_argument_group("frames and camera")
    g.add_argument("--frames", "--frame", dest="frames", default=None,
                   help="frame K or range A:B[:STEP] (default 0)")
    g.add_argument("--size", default="1024x768", help="WxH in pixels (default 1024x768)")
    g.add_argument("--eye", default=None, help="X,Y,Z camera position")
    g.add_argument("--target", default=None, help="X,Y,Z point looked at (default: scene centre)")
    g.add_argument("--up", default="0,0,1", help="X,Y,Z up vector (default 0,0,1)")
    g.add_argument("--fov", type=float, default=30.0, help="vertical field of view, degrees")
    g.add_argument("--view-dir", default="-1,1.3,-0.9",
                   help="X,Y,Z viewing direction for the fitted camera")
    g.add_argument("--orbit", type=int, nargs="?", const=0, default=None, metavar="N",
                   help="rotate the camera about --up through the target, 360/N degrees per "
                        "image: N images of one frame (default 100), or one image per frame "
                        "of a sequence (default N: one orbit over the sequence)")
    g.add_argument("--camera-path", default=None, metavar="PATH.json",
                   help="keyframed camera path (format in docs/render.md)")
    g = p.add_argument_group("colours and lighting")
    g.add_argument("--color", default=None, help="R,G,B linear colour for all particles")
    g.add_argument("--color-by", default=None, help="attribute name (or 'type') to colour by")
    g.add_argument("--cmap", default="viridis", help="matplotlib colormap for --color-by")
    g.add_argument("--range", dest="vrange", default=None, help="LO,HI of the colormap")
    g.add_argument("--light", default=None,
                   help="phong: X,Y,Z direction towards the light, camera frame (right, up, back)")
    g.add_argument("--background", default="1,1,1", help="R,G,B linear background")
    g.add_argument("--visibility", choices=["raster", "raycast"], default=None,
                   help="how each pixel's sphere is found (default: the renderer's, raster)")
    g.add_argument("--aa", type=int, default=None,
                   help="supersampling: AA x AA rays per pixel (default 2; 1 with --bench and "
                        "the reference shadings, which sample within the pixel themselves)")


@dataclass(frozen=True)
class _Shot:
    """One image of the output: its position, the data frame shown, the camera."""

    index: int
    frame: int
    camera: object
    name: int  # the number that fills the %d of output patterns


# --------------------------------------------------------------------------- checks

def _shading_options(args: argparse.Namespace, store) -> dict:
    """Validate shading-specific options; keyword arguments for ``render``."""
    sh = args.shading
    if sh == "plt" and store is None:
        raise UsageError(f"--shading plt needs a store with baked textures, and {args.file} is "
                         f"a particle file (make one: luxel bake {args.file} -o OUT.zarr)")
    if args.plt is not None and sh != "plt":
        raise UsageError("--plt applies to --shading plt")
    ref_only = {"--samples": args.samples, "--seed": args.seed, "--time-budget": args.time_budget,
                "--bounces": args.bounces, "--albedo": args.albedo, "--sky": args.sky,
                "--sun": args.sun, "--max-distance": args.max_distance}
    if sh not in REFERENCE:
        given = [k for k, v in ref_only.items() if v is not None]
        if given:
            raise UsageError(f"{', '.join(given)} apply to --shading reference-ao/reference-di")
        if args.light and sh == "plt":
            raise UsageError("--light applies to the phong shadings")
        return {}
    if sh == "reference-ao":
        given = [k for k in ("--bounces", "--albedo", "--sky") if ref_only[k] is not None]
        if given:
            raise UsageError(f"{', '.join(given)} apply to --shading reference-di")
    if args.light:
        raise UsageError("--light applies to the phong shadings")
    if args.samples is not None and args.samples < 1:
        raise UsageError(f"--samples must be >= 1, got {args.samples}")
    if args.time_budget is not None and not args.time_budget > 0:
        raise UsageError(f"--time-budget must be positive, got {args.time_budget}")
    kw = {"model": model_from_args("ao" if sh == "reference-ao" else "di", args),
          "samples": args.samples, "seed": 0 if args.seed is None else args.seed}
    if args.time_budget is not None:
        kw["time_budget"] = args.time_budget
    return kw


def _base_camera(args: argparse.Namespace, frame, wh: tuple[int, int]):
    from ..rendering import Camera

    w, h = wh
    up = floats(args.up, 3, "--up")
    if args.eye is None:
        cam = Camera.fit(frame, direction=floats(args.view_dir, 3, "--view-dir"), up=up,
                         fov_y=args.fov, width=w, height=h)
        if args.target is not None:
            cam = cam.replace(target=floats(args.target, 3, "--target"))
        return cam
    eye = floats(args.eye, 3, "--eye")
    if args.target is None:
        lo, hi = frame.bounds()
        target = tuple(0.5 * (lo + hi))
    else:
        target = floats(args.target, 3, "--target")
    return Camera(eye, target, up, args.fov, w, h)


def _shots(args: argparse.Namespace, frames: list[int], base) -> list[_Shot]:
    """Pair data frames with cameras: fixed, orbit or keyframed path (docs/render.md)."""
    from ..rendering.camera_path import load_camera_path

    m = len(frames)
    if args.camera_path is not None:
        path = load_camera_path(args.camera_path, fps=args.fps, target=base.target, up=base.up,
                                fov=base.fov_y)
        n = path.n_frames if m == 1 else m
        cams = path.cameras(range(n), base.width, base.height)
    elif args.orbit is not None:
        if args.orbit < 0:
            raise UsageError(f"--orbit N needs N >= 1, got {args.orbit}")
        if m == 1:
            n = args.orbit or ORBIT_DEFAULT
            cams = base.orbit(n)
        else:
            per = args.orbit or m  # images per full turn
            cams = base.orbit(m, degrees=360.0 * m / per)
            n = m
    else:
        n, cams = m, [base] * m
    if m == 1:
        return [_Shot(i, frames[0], c, i) for i, c in enumerate(cams)]
    return [_Shot(i, k, c, k) for i, (k, c) in enumerate(zip(frames, cams))]


def _check_cameras(shots: list[_Shot], frame, source: str) -> None:
    """Refuse a camera inside a particle (any camera, against the first frame) or one that
    sees nothing (the first image), before anything is rendered."""
    from ..errors import RenderError
    from ..rendering.series import eye_inside, particles_in_view

    seen = set()
    for s in shots:
        if s.camera in seen:
            continue
        seen.add(s.camera)
        i = eye_inside(frame, s.camera)
        if i >= 0:
            what = f", image {s.index}" if len(shots) > 1 else ""
            raise RenderError(f"{source}, frame {shots[0].frame}{what}: the camera eye "
                              f"{_fmt(s.camera.eye)} is inside particle {i}")
    c = shots[0].camera
    if particles_in_view(frame, c) == 0:
        raise RenderError(f"{source}, frame {shots[0].frame}: the camera sees no particle (eye "
                          f"{_fmt(c.eye)}, looking at {_fmt(c.target)}, fov {c.fov_y:g})")


def _fmt(v) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"


def _outputs(args: argparse.Namespace, shots: list[_Shot]) -> tuple[list, list]:
    """PNG and npy paths per shot (None where not written)."""
    n = len(shots)
    names = [s.name for s in shots]

    def expand(pattern: str | None, default: str | None, flag: str) -> list:
        if pattern is None and default is None:
            return [None] * n
        out = pattern or default
        if n == 1:
            return [Path(out)]
        if "%" not in out:
            stem = Path(out)
            out = str(stem.with_name(stem.stem + "_%04d" + stem.suffix))
        try:
            paths = [Path(out % k) for k in names]
        except (TypeError, ValueError):
            raise UsageError(f"{flag} {out!r}: the pattern needs one integer field like %04d") \
                from None
        if len(set(paths)) != n:
            raise UsageError(f"{flag} {out!r} gives the same file name to several images")
        return paths

    stem = Path(args.file.rstrip("/")).stem
    default_png = None if (args.movie and not args.output) else \
        stem + (".png" if n == 1 else "_%04d.png")
    return expand(args.output, default_png, "-o"), expand(args.npy, None, "--npy")


# --------------------------------------------------------------------------- run

def run(args: argparse.Namespace) -> int:
    import numpy as np

    from ..config import get_threads
    from ..errors import CameraError, RenderError
    from ..rendering import Phong, resolve_rep, write_npy, write_png
    from ..rendering import render as render_image
    from ..rendering.image import to_srgb8
    from ..rendering.series import MovieWriter, prefetch

    wh = size(args.size)
    if args.orbit is not None and args.camera_path is not None:
        raise UsageError("give --orbit or --camera-path, not both")
    if args.bench and (args.orbit is None or args.output or args.npy or args.movie):
        raise UsageError("--bench needs --orbit N and writes no images (no -o/--npy/--movie)")
    if args.color is not None and args.color_by is not None:
        raise UsageError("give --color or --color-by, not both")
    if args.aa is not None and not 1 <= args.aa <= 16:
        raise UsageError(f"--aa must be in 1..16, got {args.aa}")
    if not args.exposure > 0:
        raise UsageError(f"--exposure must be positive, got {args.exposure}")
    if not 0 <= args.crf <= 51:
        raise UsageError(f"--crf must be in 0..51 (x264), got {args.crf}")
    fps = 30.0 if args.fps is None else args.fps
    if not fps > 0:
        raise UsageError(f"--fps must be positive, got {args.fps}")

    store = None
    if is_store(args.file):
        from ..store import open as open_store

        if args.format or args.radius is not None:
            raise UsageError("--format and --radius apply to particle files, not stores")
        store = open_store(args.file)
        scene = store.scene
        source = str(store.path)
    else:
        from ..io import read

        scene = read(args.file, **read_kwargs(args))
        source = args.file
    frames = frame_range(args.frames, len(scene), source)
    if not frames:
        raise UsageError(f"--frames {args.frames} selects no frame ({source} has {len(scene)})")
    if args.bench and len(frames) > 1:
        raise UsageError("--bench renders an orbit around one frame; give --frames K")
    kw = _shading_options(args, store)
    reps: dict[int, str] = {}
    if args.shading == "plt":
        for k in dict.fromkeys(frames):
            reps[k] = resolve_rep(store, k, args.plt or "raw")
    colors = floats(args.color, 3, "--color") if args.color else args.color_by
    vrange = floats(args.vrange, 2, "--range") if args.vrange else None
    kw.update(colors=colors, cmap=args.cmap, color_range=vrange,
              background=floats(args.background, 3, "--background"),
              supersample=args.aa or (1 if args.bench or args.shading in REFERENCE else 2))
    if args.visibility is not None:
        kw["visibility"] = args.visibility
    if args.shading.startswith("phong"):
        kw["phong"] = Phong(light=floats(args.light, 3, "--light")) if args.light else Phong()

    first = scene[frames[0]]
    base = _base_camera(args, first, wh)
    shots = _shots(args, frames, base)
    _check_cameras(shots, first, source)
    pngs, npys = ([], []) if args.bench else _outputs(args, shots)

    render_mod = importlib.import_module("luxel.rendering")  # the attribute luxel.render is the function

    def load(k: int):
        """Everything an image of frame k needs, prepared in the prefetch thread."""
        from ..accel import build

        f = first if k == frames[0] else scene[k]
        plts = None
        if args.shading == "plt":
            plts = render_mod.load_plts(store, frame=k, rep=reps[k])
        raster = kw.get("visibility", _default("visibility")) == "raster"
        if raster and hasattr(render_mod, "bricks_for"):
            render_mod.bricks_for(f)  # the splatting bricks, cached per frame by the renderer
        # PLT shading after splatting traces no ray: it needs no acceleration structure.
        acc = None if args.shading == "plt" and raster else build(f)
        return f, acc, plts

    def shade(s: _Shot, data, out, bar=None):
        f, acc, plts = data
        extra = dict(kw)
        if plts is not None:
            extra["plts"] = plts
        if bar is not None:
            extra["progress"] = bar
        try:
            return render_image(f, s.camera, args.shading, accel=acc, out=out,
                                return_hits=True, **extra)
        except (RenderError, CameraError) as exc:
            what = f", image {s.index}" if len(shots) > 1 and s.name != s.frame else ""
            raise RenderError(f"{source}, frame {s.frame}{what}: {exc}") from None

    if args.bench:
        return _bench(args, shots, load(shots[0].frame), shade, source, reps, wh, kw)

    buf = np.empty((wh[1], wh[0], 3), np.float32)
    done: list[Path] = []
    movie = MovieWriter(args.movie, fps=fps, crf=args.crf) if args.movie else None
    t0 = time.perf_counter()
    try:
        with (movie if movie is not None else _Null()), \
                progress(len(shots), "render", args.quiet) as bar:
            samples_bar = _SampleBar(args.quiet) if len(shots) == 1 and \
                args.shading in REFERENCE else None
            for s, (shot_frame, data) in zip(shots, prefetch((s.frame for s in shots), load,
                                                              threads=get_threads())):
                img, hits = shade(s, data, buf, samples_bar)
                if not (hits >= 0).any():
                    if s.index == 0:  # nothing written yet: refuse rather than write blanks
                        raise RenderError(f"{source}, frame {s.frame}: the camera sees no "
                                          f"particle (eye {_fmt(s.camera.eye)})")
                    log.warning("%s, frame %d, image %d: no particle in view", source, s.frame,
                                s.index)
                if pngs[s.index] is not None:
                    done.append(write_png(pngs[s.index], img, exposure=args.exposure))
                if npys[s.index] is not None:
                    done.append(write_npy(npys[s.index], img))
                if movie is not None:
                    movie.write(to_srgb8(img, args.exposure))
                bar.update(1)
            if samples_bar is not None:
                samples_bar.close()
    except (KeyboardInterrupt, SystemError) as exc:
        if not interrupted(exc):
            raise
        kept = f"; the {len(done)} file(s) written are kept" if done else ""
        mv = f"; {args.movie} was not written" if movie is not None else ""
        print(f"luxel render: interrupted{kept}{mv}", file=sys.stderr)
        raise
    dt = time.perf_counter() - t0
    if not args.quiet:
        outs = [p for p in pngs if p is not None] or [p for p in npys if p is not None]
        where = [] if not outs else [str(outs[0]) if len(outs) == 1 else f"{outs[0]} .. {outs[-1]}"]
        if movie is not None:
            where.append(f"{args.movie} ({len(shots) / fps:.2f} s at {fps:g} fps)")
        print(f"wrote {', '.join(where)} ({len(shots)} image(s), {wh[0]}x{wh[1]}, "
              f"{args.shading}, {dt:.2f} s)")
    return 0


class _Null:
    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return None


class _SampleBar:
    """``progress=`` callable of the reference renderer: a bar of samples per pixel."""

    def __init__(self, quiet: bool) -> None:
        self._quiet = quiet
        self._bar = None

    def __call__(self, done: int, total: int) -> None:
        if self._bar is None:
            self._bar = progress(int(total), "samples", self._quiet, unit="spp")
        self._bar.total = int(total)
        self._bar.update(int(done) - self._bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def _bench(args, shots, data, shade, source, reps, wh, kw) -> int:
    """N images of the orbit after one warm-up image (kernels compiled, caches warm), into
    one reused buffer with one acceleration structure; prints one JSON line."""
    import numpy as np

    from .. import __version__
    from ..config import get_threads

    buf = np.empty((wh[1], wh[0], 3), np.float32)
    shade(shots[0], data, buf)  # warm-up, not timed
    t0 = time.perf_counter()
    for s in shots:
        shade(s, data, buf)
    dt = time.perf_counter() - t0
    f = data[0]
    print(json.dumps({
        "fps": round(len(shots) / dt, 3), "frames": len(shots), "seconds": round(dt, 6),
        "shading": args.shading, "plt": reps.get(shots[0].frame), "particles": len(f),
        "size": f"{wh[0]}x{wh[1]}", "aa": kw["supersample"], "threads": get_threads(),
        "visibility": kw.get("visibility", _default("visibility")), "input": source, "frame": shots[0].frame,
        "samples": kw.get("samples"), "luxel": __version__}))
    return 0


def _default(param: str):
    """The renderer's default for keyword ``param`` (None if it has no such parameter)."""
    import inspect

    render_fn = importlib.import_module("luxel.rendering").render
    p = inspect.signature(render_fn).parameters.get(param)
    return None if p is None or p.default is inspect.Parameter.empty else p.default
