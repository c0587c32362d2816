"""``luxel bake INPUT -o OUT.zarr``: bake per-particle luminance textures into a store
(resumable: run the same command again after an interruption)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ._util import (UsageError, cluster_of, cluster_options, frame_range, in_flags, is_store,
                    model_from_args, model_options, read_options)


def add_parser(sub, common: argparse.ArgumentParser) -> None:
    p = sub.add_parser("bake", parents=[common], help="bake luminance textures into a store",
                       description="Bake per-particle luminance textures (ambient occlusion or "
                                   "diffuse interreflection) of INPUT into the store OUT.zarr. "
                                   "Interrupt it at any point and run the same command again: it "
                                   "continues where it stopped, with the same result.")
    p.add_argument("input", help="particle file, or a luxel store to bake in place")
    read_options(p)
    p.add_argument("-o", "--output", default=None, help="the store (.zarr) to create or resume")
    p.add_argument("--model", choices=["ao", "di"], default="ao",
                   help="ao: ambient occlusion; di: diffuse interreflection")
    model_options(p, defaults=True)
    p.add_argument("--res", type=int, default=16, help="texels per side (default 16)")
    p.add_argument("--samples", type=int, default=None,
                   help="samples per texel (default: the model's, see docs/baking.md; for "
                        "--estimator gather, those of the final pass)")
    p.add_argument("--estimator", choices=["gather", "path"], default=None,
                   help="di only: gather (default: a (B-1)-bounce pre-pass, then one ray per "
                        "sample and a texture lookup) or path (full paths, for validation)")
    p.add_argument("--prepass-samples", type=int, default=None,
                   help="di gather: samples per texel of the pre-pass (default 6)")
    p.add_argument("--counts", choices=["uniform", "neighbours", "overlaps"], default=None,
                   help="samples per texel of each particle: uniform; ao: neighbours (the "
                        "default without --samples: fewer for particles with many close "
                        "neighbours); di: overlaps (the default without --samples: more, "
                        "unshrunk, for particles that overlap a neighbour)")
    p.add_argument("--denoise", type=float, default=None, metavar="KAPPA",
                   help="texel-space shrinkage after sampling (ao: default 0.5 without "
                        "--samples, else 0: the plain means; di: default 1 without --samples, "
                        "else 0)")
    p.add_argument("--ao-estimator", choices=["split", "rays"], default=None,
                   help="ao: split (the default without --samples, --counts, --denoise: near "
                        "caps and far rays apart) or rays (each texel its own samples' mean: "
                        "every bake before session 9)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--frames", default=None, help="frame K or range A:B[:STEP] (default: all)")
    p.add_argument("--dtype", choices=["uint8", "float16"], default="uint8",
                   help="texel storage (default uint8, as the paper)")
    p.add_argument("--parametrization", choices=["latlong", "equal-area"], default="latlong")
    p.add_argument("--sampler", choices=["sobol", "random"], default="sobol")
    p.add_argument("--chunk-size", type=int, default=None, help="particles per chunk")
    p.add_argument("--force", action="store_true",
                   help="discard an existing bake made with other parameters")
    cluster_options(p)


def prepare_store(input_path: str | os.PathLike[str], output: str | os.PathLike[str] | None,
                  read_options: dict | None = None):
    """The store to bake into: ``output`` (see :func:`luxel.store.for_file`), or
    ``input_path`` itself when it is a store and no other output is given. No ``-o`` for a
    particle file is a UsageError; the library's "choose another output" becomes "-o"."""
    from ..errors import BakeError
    from ..store import for_file
    from ..store import open as open_store

    src = Path(input_path)
    out = Path(output) if output is not None else None
    if is_store(src) and (out is None or out.resolve() == src.resolve()):
        return open_store(src, mode="r+")
    if out is None:
        raise UsageError(f"{src}: give -o OUT.zarr (the store to bake into)")
    try:
        return for_file(src, out, read_options)
    except BakeError as exc:
        raise BakeError(str(exc).replace("choose another output", "choose another -o")) from None


def run(args: argparse.Namespace) -> int:
    from ..baking import Recipe
    from ..errors import BakeError, StoreError

    model = model_from_args(args.model, args)
    if args.model == "ao" and (args.estimator or args.prepass_samples is not None):
        raise UsageError("--estimator and --prepass-samples are for --model di")
    if args.model == "di" and args.counts == "neighbours":
        raise UsageError("--counts neighbours is for --model ao (di: uniform or overlaps)")
    if args.model == "ao" and args.counts == "overlaps":
        raise UsageError("--counts overlaps is for --model di (ao: uniform or neighbours)")
    if args.model == "di" and args.ao_estimator is not None:
        raise UsageError("--ao-estimator is for --model ao")
    opts = {} if args.radius is None else {"radius": args.radius}
    if args.format:
        opts["format"] = args.format
    if args.topology:
        opts["topology"] = args.topology
    try:
        # Checked before anything is read or written.
        recipe = Recipe(model, args.res, args.samples, args.estimator, args.prepass_samples,
                        args.seed, args.parametrization, args.sampler, args.counts, args.denoise,
                        args.ao_estimator)
        cl = None
        spec = cluster_of(args)
        if spec is not None:
            cl = _connect(spec, args)
        try:
            st = prepare_store(args.input, args.output, opts)
            return _bake(args, st, recipe, cl)
        finally:
            if cl is not None:
                cl.close()
    except (BakeError, StoreError) as exc:
        # The library speaks of parameters; this command of its flags.
        raise type(exc)(in_flags(str(exc))) from None


def _connect(spec: str, args: argparse.Namespace):
    """The cluster, checked before anything is written: the scheduler answers, and its
    workers see the input and the output (or the directory it is to be made in), and no
    other run is baking the output."""
    from ..baking.cluster import connect
    from ..baking.lock import check

    cl = connect(spec, args.threads)
    try:
        paths = [args.input] + ([args.output] if args.output is not None else [])
        cl.check_paths(paths)
        out = Path(args.output if args.output is not None else args.input)
        if is_store(out):
            check(out)
    except BaseException:
        cl.close()
        raise
    return cl


def _bake(args: argparse.Namespace, st, recipe, cl) -> int:
    from ..baking import CHUNK_SIZE, adopt_sampling, bake_to_store
    from ..errors import BakeError, StoreError

    try:
        source = f"the store {st.path}"
        frames = None if args.frames is None else frame_range(args.frames, st.n_frames, source)
        if frames is not None and not frames:
            raise UsageError(f"--frames {args.frames} selects no frame (the store has "
                             f"{st.n_frames})")
        ks = list(range(st.n_frames)) if frames is None else frames
        if not args.force and (args.samples, args.estimator, args.prepass_samples, args.counts,
                               args.denoise, args.ao_estimator) == (None,) * 6:
            recipe, note = adopt_sampling(st, recipe, ks)
            if note and not args.quiet:
                print(f"luxel: {in_flags(note)}", file=sys.stderr)
        res = bake_to_store(st, recipe, frames=ks, progress=not args.quiet, force=args.force,
                            dtype=args.dtype, chunk_size=args.chunk_size or CHUNK_SIZE,
                            client=None if cl is None else cl.client,
                            threads=None if cl is None else cl.threads)
    except (BakeError, StoreError) as exc:
        # The library speaks of parameters; this command of its flags.
        raise type(exc)(in_flags(str(exc))) from None
    if not args.quiet:
        rate = res["rays"] / res["seconds"] / 1e6 if res["seconds"] > 0 else 0.0
        print(f"baked {st.path}: frames {res['frames'][0]}..{res['frames'][-1]}, "
              f"{res['chunks_baked']} chunk(s) baked, {res['chunks_skipped']} already done, "
              f"{res['seconds']:.1f} s, {rate:.1f} Mrays/s")
    return 0
