"""``luxel bake INPUT -o OUT.zarr``: bake per-particle luminance textures into a store
(resumable: run the same command again after an interruption)."""

from __future__ import annotations

import argparse

from ._util import UsageError, frame_range, model_from_args, model_options, read_options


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
                   help="samples per texel (default: the model's, see docs/bake.md; for "
                        "--estimator gather, those of the final pass)")
    p.add_argument("--estimator", choices=["gather", "path"], default=None,
                   help="di only: gather (default: a (B-1)-bounce pre-pass, then one ray per "
                        "sample and a texture lookup) or path (full paths, for validation)")
    p.add_argument("--prepass-samples", type=int, default=None,
                   help="di gather: samples per texel of the pre-pass (default 6)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--frames", default=None, help="frame K or range A:B[:STEP] (default: all)")
    p.add_argument("--dtype", choices=["uint8", "float16"], default="uint8",
                   help="texel storage (default uint8, as the paper)")
    p.add_argument("--parametrization", choices=["latlong", "equal-area"], default="latlong")
    p.add_argument("--sampler", choices=["sobol", "random"], default="sobol")
    p.add_argument("--chunk-size", type=int, default=None, help="particles per chunk")
    p.add_argument("--force", action="store_true",
                   help="discard an existing bake made with other parameters")


def run(args: argparse.Namespace) -> int:
    from ..baking import CHUNK_SIZE, bake_to_store, prepare_store

    model = model_from_args(args.model, args)
    if args.model == "ao" and (args.estimator or args.prepass_samples is not None):
        raise UsageError("--estimator and --prepass-samples are for --model di")
    opts = {} if args.radius is None else {"radius": args.radius}
    if args.format:
        opts["format"] = args.format
    if args.topology:
        opts["topology"] = args.topology
    st = prepare_store(args.input, args.output, opts)
    source = f"the store {st.path}"
    frames = None if args.frames is None else frame_range(args.frames, st.n_frames, source)
    if frames is not None and not frames:
        raise UsageError(f"--frames {args.frames} selects no frame (the store has {st.n_frames})")
    res = bake_to_store(st, model, args.res, args.samples, args.seed, frames,
                        progress=not args.quiet, force=args.force, dtype=args.dtype,
                        chunk_size=args.chunk_size or CHUNK_SIZE,
                        parametrization=args.parametrization, sampler=args.sampler,
                        estimator=args.estimator, prepass_samples=args.prepass_samples)
    if not args.quiet:
        rate = res["rays"] / res["seconds"] / 1e6 if res["seconds"] > 0 else 0.0
        print(f"baked {st.path}: frames {res['frames'][0]}..{res['frames'][-1]}, "
              f"{res['chunks_baked']} chunk(s) baked, {res['chunks_skipped']} already done, "
              f"{res['seconds']:.1f} s, {rate:.1f} Mrays/s")
    return 0
