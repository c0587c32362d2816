"""Process-wide policy: numba compilation flags and the thread count.

All numba kernels in luxel are compiled through :data:`njit` / :data:`pjit` so that one
place decides the flags:

* ``cache=True``: kernels are compiled once per machine and loaded from ``__pycache__``
  afterwards (a warm start costs a fraction of a second instead of tens of seconds).
* ``fastmath``: only the flags that cannot change the meaning of NaN/inf
  (``nsz``, ``arcp``, ``contract``, ``afn``); ``nnan``/``ninf`` are excluded because the
  traversal kernels rely on ``inf`` for "no hit" and validation relies on ``isnan``.
* ``nogil=True`` so kernels can also be driven from Python threads.

The cache lives in ``$XDG_CACHE_HOME/luxel/numba/<hash>`` (default ``~/.cache``), where the
hash covers every source file of the package. numba invalidates a cached kernel only when
*its own* file changes, not when a kernel it inlines from another file does; keying the
whole cache on all sources makes a stale kernel impossible after any edit or upgrade. Set
``LUXEL_NUMBA_CACHE=0`` to disable the on-disk cache, or ``NUMBA_CACHE_DIR`` to choose the
folder yourself (then stale caches are your responsibility).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
from collections.abc import Iterator
from functools import partial
from pathlib import Path

import warnings

import numba
from numba.core.errors import NumbaIRAssumptionWarning

# numba's own "internal pedantic check" fires when several copies of an inlined traversal
# meet in one kernel; the compiled code is unaffected, so keep it from users' consoles.
warnings.filterwarnings("ignore", category=NumbaIRAssumptionWarning)

FASTMATH: frozenset[str] = frozenset({"nsz", "arcp", "contract", "afn"})
_CACHE = os.environ.get("LUXEL_NUMBA_CACHE", "1") != "0"


def _source_hash() -> str:
    """Short hash of every .py file of the luxel package (names and contents)."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha1(numba.__version__.encode())
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


if _CACHE and not os.environ.get("NUMBA_CACHE_DIR"):
    _base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "luxel" / "numba"
    numba.config.CACHE_DIR = str(_base / _source_hash())

#: Decorator for serial kernels.
njit = partial(numba.njit, cache=_CACHE, nogil=True, fastmath=set(FASTMATH))
#: Decorator for kernels that use ``numba.prange`` over the available threads.
pjit = partial(numba.njit, cache=_CACHE, nogil=True, fastmath=set(FASTMATH), parallel=True)


def max_threads() -> int:
    """Number of threads numba may use at most (the cores available to this process)."""
    return int(numba.config.NUMBA_NUM_THREADS)


def get_threads() -> int:
    """Number of threads parallel kernels use now."""
    return int(numba.get_num_threads())


def set_threads(n: int | None) -> int:
    """Use ``n`` threads in parallel kernels (``None`` or 0: all cores). Returns the number set."""
    top = max_threads()
    if n is None or n <= 0:
        n = top
    n = max(1, min(int(n), top))
    numba.set_num_threads(n)
    return n


@contextlib.contextmanager
def threads(n: int | None) -> Iterator[int]:
    """Context manager: run the enclosed parallel kernels on ``n`` threads, then restore."""
    old = get_threads()
    try:
        yield set_threads(n)
    finally:
        numba.set_num_threads(old)
