"""What each dependency costs a fresh install: time and disk, base and every extra.

Makes a fresh virtual environment under a temporary folder, installs luxel editable with no
extras (the base), then adds the extras one by one, and prints a Markdown table: seconds and
MB (the environment's size on disk) each step added, and the largest packages on disk.
Times include pip's resolution and unpacking, with whatever wheel cache and find-links this
machine's pip has (noted in the output); compare rows of the same run.

    python bench/bench_install.py [--extras movie,diff,io,notebook,test]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def du_mb(p: Path) -> float:
    total = 0
    for dirpath, _, files in os.walk(p):
        for f in files:
            try:
                total += os.lstat(os.path.join(dirpath, f)).st_size
            except OSError:
                pass
    return total / 2**20


def pip(venv: Path, *args: str) -> float:
    t = time.perf_counter()
    subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "install", "-q", *args],
                   check=True, cwd=ROOT)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--extras", default="movie,diff,io,notebook,test")
    ap.add_argument("--keep", action="store_true")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="luxel-install-"))
    venv = tmp / "venv"
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    print(f"venv: {time.perf_counter() - t:.1f} s, {du_mb(venv):.0f} MB; "
          f"PIP_FIND_LINKS={os.environ.get('PIP_FIND_LINKS')!r}", flush=True)
    rows = []
    size = du_mb(venv)
    s = pip(venv, "-e", ".")
    new = du_mb(venv)
    rows.append(("base: `pip install -e .`", s, new - size))
    size = new
    for extra in a.extras.split(","):
        s = pip(venv, "-e", f".[{extra}]")
        new = du_mb(venv)
        rows.append((f"+ `[{extra}]`", s, new - size))
        size = new
    print("\n| step | seconds | MB added |\n|---|---|---|")
    for name, sec, mb in rows:
        print(f"| {name} | {sec:.1f} | {mb:.0f} |")
    sp = next((venv / "lib").glob("python*/site-packages"))
    sizes = sorted(((du_mb(p), p.name) for p in sp.iterdir() if p.is_dir()
                    and not p.name.endswith(("dist-info", "__pycache__"))), reverse=True)
    print("\nlargest packages (MB): " + ", ".join(f"{n} {m:.0f}" for m, n in sizes[:15]))
    if not a.keep:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
