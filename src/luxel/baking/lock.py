"""One bake at a time per store: a lock file, ``<store>/luxel-bake.lock``.

The file (JSON: host, pid, started) is made with ``O_CREAT | O_EXCL`` when a bake starts and
removed when it ends; while it runs, its holder touches it every :data:`HEARTBEAT_S` seconds.
A lock is stale, and taken over, when its process is gone (same host) or when it has not
been touched for :data:`STALE_S` seconds (another host: a client killed there). A live one is
a BakeError before anything is written.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

from ..errors import BakeError

__all__ = ["LOCK_NAME", "bake_lock"]

LOCK_NAME = "luxel-bake.lock"
HEARTBEAT_S = 10.0
STALE_S = 60.0


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def holder(store_path: str | os.PathLike[str]) -> dict | None:
    """The live holder of the store's bake lock ({host, pid, started}), or None."""
    p = Path(store_path) / LOCK_NAME
    try:
        info = json.loads(p.read_text())
        age = time.time() - p.stat().st_mtime
    except (OSError, ValueError):
        return None
    if info.get("host") == socket.gethostname():
        return info if _alive(int(info.get("pid", -1))) and int(info["pid"]) != os.getpid() \
            else None
    return info if age < STALE_S else None


def check(store_path: str | os.PathLike[str]) -> None:
    """BakeError if another run holds the store's bake lock (reads only)."""
    info = holder(store_path)
    if info is not None:
        raise BakeError(f"{store_path} is being baked by another run (process {info.get('pid')} "
                        f"on {info.get('host')}, since {info.get('started')}); wait for it to "
                        f"end, or, if it is dead, delete {Path(store_path) / LOCK_NAME}; "
                        "nothing was written")


@contextlib.contextmanager
def bake_lock(store_path: str | os.PathLike[str]) -> Iterator[None]:
    """Hold the store's bake lock for the enclosed bake (BakeError if a live run holds it)."""
    p = Path(store_path) / LOCK_NAME
    check(store_path)
    info = {"host": socket.gethostname(), "pid": os.getpid(),
            "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    for _ in range(2):
        try:
            fd = os.open(p, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            break
        except FileExistsError:
            check(store_path)  # stale (checked): replace it
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
    else:
        raise BakeError(f"{store_path}: cannot take the bake lock {p}")
    with os.fdopen(fd, "w") as f:
        json.dump(info, f)
    stop = threading.Event()

    def beat() -> None:
        while not stop.wait(HEARTBEAT_S):
            with contextlib.suppress(OSError):
                os.utime(p)

    t = threading.Thread(target=beat, name="luxel-bake-lock", daemon=True)
    t.start()
    try:
        yield
    finally:
        stop.set()
        with contextlib.suppress(OSError):
            if json.loads(p.read_text()).get("pid") == os.getpid():
                p.unlink()
