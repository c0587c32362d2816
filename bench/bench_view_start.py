"""Time from ``luxel view FILE`` to the first frame drawn in the page, cold and warm.

Cold: an empty numba cache (``XDG_CACHE_HOME`` set to a fresh temporary folder, so every
kernel is compiled); warm: the same folder again (every kernel loaded from the cache). The
store beside the file is removed before each run (``--keep-store`` keeps it), so each run
also creates the store, and the background bake starts after the warm-up as for a user.

The page is Debian's Chromium, headless, as in tests/test_view_browser.py; its WebGL is
llvmpipe (software), so ``auto`` picks server-side rendering: the first frame is the
server's first CPU-rendered frame, drawn into the page, or, while the server still compiles
(a cold start), the page's own WebGL stand-in; both times are reported. The time is from just before the
process is started to the page's ``window.luxel.firstFrame()`` (epoch ms, from the page's
clock; same machine).

    python bench/bench_view_start.py FILE [--runs cold,warm] [--size 1024x768]
        [--src DIR] [--cache DIR] [--render client|server]
    python bench/bench_view_start.py --demo [--runs cold,warm]

``--demo`` times ``luxel demo --no-browser`` instead (what ``make demo`` runs once the
install is done; a fresh output folder each run): the address, the viewer's first frames,
and when the page's status poll (``/api/status``, every 0.7 s) saw the demo's bake's first
preview chunk (``first_preview_s``: luxel/view/preview.py; or its first real chunk, for a
version without a preview) and its first real chunk (``first_chunk_s``). ``--chunk`` does
the same for ``luxel view FILE`` (e.g. ``-- --bake di``).

``--src DIR`` runs the viewer from another checkout's ``src`` (PYTHONPATH), so that an old
and a new version can be interleaved under the same load; the server's warm-up report
(``/api/status``: when each step was compiled by a worker and loaded) is printed too.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--no-sandbox", "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--use-gl=angle",
         "--use-angle=gl-egl", "--ignore-gpu-blocklist"]


def cpu_seconds(root: int) -> dict[str, float]:
    """CPU seconds (user + system) used so far by the living descendants of process
    ``root``, by kind: the viewer's server, its warm-up workers, the bake, Chromium."""
    tick = os.sysconf("SC_CLK_TCK")
    procs: dict[int, tuple[int, float, str]] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        f = stat[stat.rindex(")") + 2:].split()
        procs[int(d.name)] = (int(f[1]), (int(f[11]) + int(f[12])) / tick, cmd)
    out: dict[str, float] = {}
    for pid, (_, cpu, cmd) in procs.items():
        q, seen = pid, 0
        while q in procs and q != root and seen < 64:
            q, seen = procs[q][0], seen + 1
        if q != root or pid == root:
            continue
        kind = ("warm-up workers" if "luxel.view.warmup" in cmd else
                "bake" if "luxel.view.live" in cmd or " bake " in cmd else
                "server" if "luxel.cli" in cmd else
                "chromium" if "chrom" in cmd else "other")
        out[kind] = round(out.get(kind, 0.0) + cpu, 2)
    return out


def one(file: Path | None, cache: Path, size: str, keep_store: bool, extra: list[str],
        src: Path | None = None, until_ready: bool = False, bake_chunk: bool = False,
        shots: Path | None = None) -> dict:
    """One start: ``luxel view FILE`` (or ``luxel demo`` when ``file`` is None)."""
    from playwright.sync_api import sync_playwright

    if file is not None:
        store = file.with_name(file.stem + ".zarr")
        if not keep_store:
            shutil.rmtree(store, ignore_errors=True)
        cmd = ["view", str(file), "--no-browser", *extra]
    else:
        out = Path(tempfile.mkdtemp(prefix="luxel-demo-"))
        cmd = ["demo", "-o", str(out), "--no-browser", *extra]
    env = dict(os.environ, XDG_CACHE_HOME=str(cache))
    env.pop("NUMBA_CACHE_DIR", None)
    if src is not None:
        env["PYTHONPATH"] = str(src)
    with sync_playwright() as p, tempfile.TemporaryDirectory() as prof:
        ctx = p.chromium.launch_persistent_context(prof, executable_path=CHROMIUM,
                                                   headless=True, args=FLAGS)
        page = ctx.new_page()
        t0 = time.time()
        proc = subprocess.Popen([sys.executable, "-m", "luxel.cli", *cmd], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        lines, url = [], None
        try:
            while url is None:
                line = proc.stdout.readline()
                if not line:
                    raise RuntimeError("luxel view exited:\n" + "".join(lines))
                lines.append(line)
                m = re.search(r"at (http://\S+)", line)
                if m:
                    url = m.group(1)
            t_url = time.time()
            page.goto(url + f"#size={size}")
            page.wait_for_function("window.luxel && window.luxel.firstFrame() !== null",
                                   timeout=600_000, polling=50)
            t_first = page.evaluate("window.luxel.firstFrame()") / 1e3
            render = page.evaluate("window.luxel.state.render")
            t_server = None
            if render == "server":  # the client mode draws every frame itself
                page.wait_for_function("window.luxel.firstServerFrame() !== null",
                                       timeout=600_000, polling=50)
                t_server = page.evaluate("window.luxel.firstServerFrame()") / 1e3
            cpu = cpu_seconds(os.getpid())  # by the first frame (the server's, if any)
            # The page's own path: when its document, modules and /api/info had arrived,
            # and when it asked the server for its first frame (seconds from the start).
            page_t = page.evaluate("""() => {
                const o = performance.timeOrigin, t = {};
                const nav = performance.getEntriesByType('navigation')[0];
                if (nav) t.document = o + nav.responseEnd;
                for (const e of performance.getEntriesByType('resource')) {
                  const k = e.name.includes('api/info') ? 'info'
                    : e.name.endsWith('viewer.js') ? 'viewer.js' : null;
                  if (k && !(k in t)) t[k] = o + e.responseEnd;
                }
                const q = window.luxel.firstRequest ? window.luxel.firstRequest() : null;
                if (q) t.request = q;
                return t;
            }""")
            page_t = {k: round(v / 1e3 - t0, 2) for k, v in page_t.items()}
            if until_ready:  # every kernel compiled: the next start is warm for all of them
                page.wait_for_function("window.luxel.status().warmup.ready === true",
                                       timeout=600_000, polling=200)
            warm = page.evaluate("fetch('api/status').then((r) => r.json())")["warmup"]
            # "ready" (every kernel of the page loaded, the fused ones too): when it was,
            # if it was by the first server frame (the fused kernels may compile for
            # minutes after it; the first frames do not wait for them).
            ready = warm.get("seconds") if warm.get("ready") else None
            chunk = preview = None
            if file is None or bake_chunk:
                # Until the bake has a chunk in the viewer (as the page's status poll sees
                # it, every 0.7 s): the first preview chunk (luxel/view/preview.py) and the
                # first chunk of the real bake.
                end = time.time() + 600
                while chunk is None and time.time() < end:
                    b = page.evaluate("window.luxel.status().bake")
                    f = b and b["frames"][0]
                    if f and preview is None and (f.get("preview_chunks_done") or f["chunks_done"]):
                        preview = round(time.time() - t0, 2)
                        if shots is not None:
                            time.sleep(1.5)  # the page's next poll fetches and draws it
                            page.screenshot(path=str(shots / f"preview-{int(time.time())}.png"))
                    if f and f["chunks_done"] > 0:
                        chunk = round(time.time() - t0, 2)
                    time.sleep(0.1)
                if shots is not None:
                    page.screenshot(path=str(shots / f"chunk-{int(time.time())}.png"))
        finally:
            proc.terminate()
            proc.wait(timeout=20)
            ctx.close()
            if file is None:
                shutil.rmtree(out, ignore_errors=True)
    return {"url_s": round(t_url - t0, 2), "first_frame_s": round(t_first - t0, 2),
            "first_server_frame_s": None if t_server is None else round(t_server - t0, 2),
            "server_ready_s": ready, "render": render, "first_preview_s": preview,
            "first_chunk_s": chunk, "cpu_s": cpu,
            "page_s": page_t,
            "warmup": {k: warm.get(k) for k in ("steps", "compiled", "seconds")}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("file", type=Path, nargs="?", default=None)
    ap.add_argument("--demo", action="store_true", help="time `luxel demo` instead")
    ap.add_argument("--runs", default="cold,warm")
    ap.add_argument("--size", default="1024x768")
    ap.add_argument("--keep-store", action="store_true")
    ap.add_argument("--cache", type=Path, default=None, help="XDG_CACHE_HOME (default: fresh)")
    ap.add_argument("--src", type=Path, default=None, help="the luxel sources to run (PYTHONPATH)")
    ap.add_argument("--render", default=None, help="luxel view --render (client, server)")
    ap.add_argument("--ready", action="store_true",
                    help="a cold run lasts until the server's warm-up is ready (every kernel "
                         "compiled), so that the warm runs after it load every kernel; else "
                         "it stops at the first frame (the fused kernels then compile during "
                         "the next start)")
    ap.add_argument("--chunk", action="store_true",
                    help="with FILE: also wait for the background bake's first chunk (the "
                         "demo always does)")
    ap.add_argument("--shots", type=Path, default=None,
                    help="a folder for a screenshot of the page at the bake's first chunk")
    ap.add_argument("extra", nargs="*", help="more `luxel view` options (after --)")
    a = ap.parse_args()
    if (a.file is None) != a.demo:
        ap.error("give FILE or --demo")
    cache = a.cache or Path(tempfile.mkdtemp(prefix="luxel-cold-cache-"))
    print(f"cache {cache}; {os.cpu_count()} cpus; load {os.getloadavg()[0]:.1f}", flush=True)
    for run in a.runs.split(","):
        extra = a.extra + (["--render", a.render] if a.render else [])
        r = one(None if a.demo else a.file.resolve(), cache, a.size, a.keep_store, extra,
                a.src, until_ready=a.ready and run == "cold", bake_chunk=a.chunk,
                shots=a.shots)
        print(f"{run}: {r} (load {os.getloadavg()[0]:.1f})", flush=True)


if __name__ == "__main__":
    main()
