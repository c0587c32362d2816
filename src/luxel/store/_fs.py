"""File-system helpers: atomic directory swaps, temporary names, stale-file clean-up, sizes.

Zarr's LocalStore writes every key (a chunk or a ``zarr.json``) to ``<name>.<uuid>.partial``
and renames it into place, so one key is never half-written. Whole nodes (a bake's ``plts``
group, a representation) are made atomic here the same way, one level up: build the
directory under a temporary name, then rename it into place.
"""

from __future__ import annotations

import errno
import os
import shutil
import time
from pathlib import Path

from ._schema import StoreError

#: Prefixes of temporary directories: ``.tmp-<name>-<pid>`` (being built) and
#: ``.old-<name>-<pid>`` (the node being replaced, between the two renames of a swap).
TMP, OLD = ".tmp-", ".old-"

#: zarr's LocalStore leaves ``*.partial`` files behind when a process dies mid-write.
PARTIAL_SUFFIX = ".partial"


def tmp_name(prefix: str, name: str) -> str:
    """A temporary directory name that records the owning process id."""
    return f"{prefix}{name}-{os.getpid()}"


def _owner_pid(entry: str) -> int | None:
    try:
        return int(entry.rsplit("-", 1)[1])
    except (IndexError, ValueError):
        return None


def pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists (so its temporary directories must be left alone)."""
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def os_error(path: str | os.PathLike[str], exc: OSError, doing: str) -> StoreError:
    """A StoreError for an OSError raised while ``doing`` something to the store at ``path``."""
    why = os.strerror(exc.errno) if exc.errno else str(exc)
    hint = ""
    if exc.errno == errno.ENOSPC:
        hint = "; free some space and run the command again (finished work is kept)"
    return StoreError(f"{path}: {doing} failed: {why}{hint}")


def swap_in(parent: Path, tmp: str, name: str) -> None:
    """Make directory ``parent/tmp`` become ``parent/name``, replacing any old ``name``.

    POSIX ``rename`` cannot replace a non-empty directory, so an old node is first renamed to
    ``.old-<name>-<pid>``, then the new one renamed in, then the old one deleted. A crash
    between the two renames leaves no ``name`` but an intact ``.old-`` directory, which
    :func:`recover` renames back (and readers fall back to, see :func:`resolve`).
    """
    dst = parent / name
    old = parent / tmp_name(OLD, name)
    had_old = dst.exists()
    if had_old:
        if old.exists():
            shutil.rmtree(old)
        os.rename(dst, old)
    os.rename(parent / tmp, dst)
    if had_old:
        shutil.rmtree(old, ignore_errors=True)


def discard(parent: Path, name: str) -> None:
    """Delete directory ``parent/name`` so that no reader ever sees part of it.

    It is renamed to a ``.tmp-`` name first (one atomic step: the node is either whole or
    gone), then deleted; a crash in between leaves only a stale ``.tmp-`` directory, which
    :func:`recover` deletes.
    """
    dst = parent / name
    if not dst.exists():
        return
    gone = parent / tmp_name(TMP, "discard-" + name)
    if gone.exists():
        shutil.rmtree(gone)
    os.rename(dst, gone)
    shutil.rmtree(gone, ignore_errors=True)


def resolve(parent: Path, name: str) -> Path | None:
    """Path of node ``name`` under ``parent``, or of its ``.old-`` copy left by a crashed swap."""
    p = parent / name
    if p.exists():
        return p
    for entry in sorted(os.listdir(parent)) if parent.is_dir() else ():
        if entry.startswith(OLD) and entry[len(OLD):].rsplit("-", 1)[0] == name:
            return parent / entry
    return None


def recover(parent: Path) -> None:
    """Clean up after crashed writers in directory ``parent`` (a ``reps/`` or frame group).

    ``.tmp-*`` directories of dead processes are deleted (unfinished work); ``.old-<name>-*``
    ones are renamed back to ``name`` if ``name`` is missing (a swap died between its renames),
    otherwise deleted.
    """
    if not parent.is_dir():
        return
    for entry in sorted(os.listdir(parent)):
        if not (entry.startswith(TMP) or entry.startswith(OLD)):
            continue
        pid = _owner_pid(entry)
        if pid is not None and pid_alive(pid):
            continue
        p = parent / entry
        if entry.startswith(OLD):
            name = entry[len(OLD):].rsplit("-", 1)[0]
            if not (parent / name).exists():
                os.rename(p, parent / name)
                continue
        shutil.rmtree(p, ignore_errors=True)


def remove_failed(path: Path, settle_s: float = 0.3) -> None:
    """Delete the temporary directory of a write that failed, and keep it deleted.

    When one chunk write of a multi-chunk zarr assignment fails, zarr re-raises at once while
    the sibling writes are still running on its I/O threads; they may re-create the
    directory after a first ``rmtree``. So delete, wait a little, and delete again until the
    directory stays gone (or ``settle_s`` has passed; a leftover is cleaned at the next
    ``open(..., "r+")`` by another process).
    """
    deadline = time.monotonic() + settle_s
    quiet = 0
    while quiet < 2 and time.monotonic() < deadline:
        if path.exists():
            shutil.rmtree(path, ignore_errors=True)
            quiet = 0
        else:
            quiet += 1
        time.sleep(0.02)


def remove_partials(root: Path, older_than_s: float = 60.0) -> int:
    """Delete zarr's ``*.partial`` files under ``root`` older than ``older_than_s`` seconds.

    They are left by a process killed mid-write and are never read; the age limit spares
    files that a live writer is about to rename. Returns how many were deleted.
    """
    cutoff = time.time() - older_than_s
    n = 0
    for dirpath, _dirs, files in os.walk(root):
        for f in files:
            if f.endswith(PARTIAL_SUFFIX):
                p = os.path.join(dirpath, f)
                try:
                    if os.stat(p).st_mtime < cutoff:
                        os.unlink(p)
                        n += 1
                except OSError:
                    pass
    return n


def disk_usage(path: Path) -> int:
    """Total size in bytes of the files under ``path`` (0 if it does not exist)."""
    total = 0
    for dirpath, _dirs, files in os.walk(path):
        for f in files:
            try:
                total += os.stat(os.path.join(dirpath, f)).st_size
            except OSError:
                pass
    return total
