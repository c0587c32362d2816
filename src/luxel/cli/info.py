"""``luxel info FILE|STORE``: particles, frames, bounds, radii, length unit and attributes of
a particle file, or what a store holds (frames, PLTs, representations with their metrics)."""

from __future__ import annotations

import argparse

from ._util import frame_range, is_store, read_kwargs, read_options


def add_parser(sub, common: argparse.ArgumentParser) -> None:
    p = sub.add_parser("info", parents=[common], help="describe a particle file or a store",
                       description="Print particles, frames, bounds, radii and attributes of "
                                   "FILE, or the frames, PLTs and representations of a store.")
    p.add_argument("file")
    read_options(p)
    p.add_argument("--frame", type=int, default=0, help="frame to describe (default 0)")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from ..io import read

    if is_store(args.file):
        return _store_info(args)
    scene = read(args.file, **read_kwargs(args))
    k = frame_range(str(args.frame), len(scene), args.file)[0]
    f = scene[k]
    lo, hi = f.bounds()
    out = [
        f"file        {args.file}",
        f"frames      {len(scene)}",
        f"frame       {k}",
        f"particles   {len(f)}",
        f"bounds      [{lo[0]:.6g}, {hi[0]:.6g}] x [{lo[1]:.6g}, {hi[1]:.6g}] x [{lo[2]:.6g}, {hi[2]:.6g}]",
        f"radii       {float(f.radii.min()):.6g} .. {float(f.radii.max()):.6g}",
        f"length unit {scene.metadata.get('length_unit', 'as in the file (the format does not say)')}",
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
        if key == "length_unit":
            continue
        if isinstance(value, (list, tuple)) and len(value) > 6:
            value = f"[{value[0]}, {value[1]}, ..., {value[-1]}] ({len(value)} values)"
        out.append(f"{key:<11} {value}")
    print("\n".join(out))
    return 0


def _store_info(args: argparse.Namespace) -> int:
    from ..store import open as open_store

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
            samples = f"{p.get('samples')} samples"
            if p.get("estimator") == "gather" and p.get("prepass_samples"):
                samples = f"gather, {p['prepass_samples']} + {p.get('samples')} samples"
            elif p.get("estimator") == "path":
                samples = f"path traced, {samples}"
            if status.get("prepass") and state != "complete":
                pre = status.get("prepass_chunks_done")
                state += f" (pre-pass: {pre} of {status['n_chunks']} chunks)"
            plt = (f"PLTs {what}, {status['res']}x{status['res']} {status['dtype']}, "
                   f"{samples}, {state}")
        reps = info["frames"][k]["reps"]
        print(f"frame {k:<5} {st.frame_n(k)} particles; {plt}" + (f"; reps {', '.join(reps)}" if reps else ""))
        for name, rep in reps.items():
            print(f"  {name:<10} " + _rep_line(rep, status))
    if "bytes" in info:
        print(f"size        {info['bytes'] / 2**20:.1f} MiB")
    return 0


def _same_bake(src: dict, status: dict | None) -> bool:
    """Was a representation made from the PLTs described by ``status``? By ``bake_id`` (stores
    since 2026-12-15), else by the bake's creation time (one-second resolution)."""
    if status is None:
        return False
    a, b = src.get("bake_id"), status.get("bake_id")
    if a is not None or b is not None:
        return a == b
    return src.get("created") == status.get("created")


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
    if isinstance(src, dict) and not _same_bake(src, status):
        text += "; stale: the PLTs were re-baked since (run luxel compress again)"
    return text
