"""``luxel view FILE|STORE``: the interactive viewer in the browser, baking in the background
(see docs/view.md)."""

from __future__ import annotations

import argparse

from ._util import read_kwargs, read_options


def add_parser(sub, common: argparse.ArgumentParser) -> None:
    """Add the ``view`` subcommand to ``sub``."""
    p = sub.add_parser("view", parents=[common], help="open the interactive viewer in the browser",
                       description="Serve the WebGL2 viewer for a store (or a particle file) on "
                                   "a local web server and open it in the browser.")
    p.add_argument("store", help="a luxel store (OUT.zarr) or any particle file luxel reads")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to bind (default 127.0.0.1: this machine only; use an SSH "
                        "tunnel to view from elsewhere)")
    p.add_argument("--port", type=int, default=0, help="TCP port (default: any free port)")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")
    p.add_argument("--mode", choices=("plt", "phong", "phong-shadows"), default=None,
                   help="initial lighting mode (default: plt when the store has textures)")
    p.add_argument("--bake", choices=("ao", "di", "none"), default="ao",
                   help="bake what is not baked yet in the background while viewing, into a "
                        "store beside a particle file (or --store): ao (default: ambient "
                        "occlusion), di (diffuse interreflection), none (show what is baked)")
    p.add_argument("--store", dest="store_path", default=None,
                   help="the store a particle file is baked into (default: FILE's name with "
                        ".zarr, beside it; an earlier run's bake there is resumed)")
    p.add_argument("--render", choices=("auto", "client", "server"), default="auto",
                   help="where frames are drawn: the browser's WebGL, the server's CPU "
                        "renderer, or auto (server when the browser's WebGL is software)")
    read_options(p)  # --format, --radius, --topology: how a particle file is read


def run(args: argparse.Namespace) -> int:
    """Serve until Ctrl-C; exit status 0. (``--threads`` is applied by the CLI's main.)"""
    from ..view import serve
    from ._util import UsageError, is_store

    if not 0 <= args.port <= 65535:
        raise UsageError(f"--port must be in 0..65535, got {args.port}")
    data = args.store
    bake = None if args.bake == "none" else args.bake
    options = {k: v for k, v in read_kwargs(args).items() if v is not None}
    if is_store(data) and options:
        raise UsageError("--format, --radius and --topology are for a particle file, not a store")
    # A cold start's kernels compile in two workers from now on, while the file is read and
    # the store made (the workers find them cached on a warm start and start nothing).
    from ..view.warmup import prebuild, prestart

    # Not with --render client: the browser draws; the workers would only delay this start
    # and share the cores with its WebGL (the warm-up starts them after the address).
    server = args.render != "client"
    workers = prestart(("u8",) if bake is not None and not is_store(data) else ()) \
        if server else []
    # A warm start builds frame 0's acceleration structure while the store is made and the
    # server starts (the first frame needs it; on a cold start a worker compiles its kernels).
    prebuilt = {}
    try:
        if not is_store(data):
            from ..io import read

            scene = read(data, **options)
            fut = prebuild(scene[0]) if server else None
            if fut is not None:
                prebuilt[0] = fut
            if bake is None:
                data = scene
            else:
                from ..view.live import store_for

                st = store_for(data, args.store_path, options, scene=scene)
                print(f"luxel view: baking into {st.path}", flush=True)
                data = st
        elif args.store_path is not None:
            raise UsageError("--store is for a particle file; STORE is baked in place")
        elif bake is not None:
            import os

            from ..store import open as open_store

            if os.access(data, os.W_OK):
                data = open_store(data, mode="r+")
            else:  # a store we may not write: shown as it is
                print(f"luxel view: {data} is not writable: nothing is baked", flush=True)
                bake = None
        query = "&".join(f"{k}={v}" for k, v in (("mode", args.mode), ("render", args.render))
                         if v is not None and not (k == "render" and v == "auto"))
        serve(data, host=args.host, port=args.port, open_browser=not args.no_browser,
              query=query, bake=bake, warm_workers=workers, prebuilt=prebuilt)
    finally:
        # The command ends (served, a file that does not open, Ctrl-C): a worker still
        # compiling or waiting for its server's answer would outlive it for nothing.
        for proc, _ in workers:
            if proc.poll() is None:
                proc.kill()
    return 0
