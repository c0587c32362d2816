"""Compressed representations: ``frames/KKKKK/reps/<name>/``, each replaced atomically.

A representation is a zarr group of arrays (codebook, indices, basis, coefficients, ...)
with attributes ``params``, ``metrics``, ``arrays`` (the array names), ``luxel_version`` and
``created``. It is written whole under ``reps/.tmp-<name>-<pid>`` and renamed into place
(:func:`luxel.store._fs.swap_in`), so a reader sees the old representation or the new one,
never a mixture, and a writer that dies leaves the old one usable.
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
import zarr

from . import _fs
from ._frames import safe_name, write_array
from ._schema import REPS, StoreError, luxel_version, now, to_json

if TYPE_CHECKING:
    from ._store import Store

#: Rows per chunk of representation arrays (per-particle indices or coefficients).
_ROWS = 1 << 16


def _check_name(store: "Store", frame: int, name: str) -> None:
    if not isinstance(name, str) or not safe_name(name) or name.startswith("."):
        raise StoreError(f"{store.where(frame)}: invalid representation name {name!r} "
                         "(letters, digits, '_', '-', '.'; not starting with '.' or '__')")


def _ensure_reps_group(store: "Store", frame: int) -> None:
    d = store.frame_dir(frame) / REPS
    if not (d / "zarr.json").is_file():
        store.group(frame, "r+").require_group(REPS)


def write_rep(store: "Store", frame: int, name: str, arrays: Mapping[str, np.ndarray],
              params: Mapping[str, Any], metrics: Mapping[str, Any]) -> None:
    """See :meth:`Store.write_rep`."""
    k = store._check_frame(frame)
    _check_name(store, k, name)
    for key in arrays:
        if not isinstance(key, str) or not safe_name(key):
            raise StoreError(f"{store.where(k)}: representation {name!r}: invalid array name {key!r}")
    attrs = {
        "params": to_json(dict(params), f"parameters of representation {name!r}"),
        "metrics": to_json(dict(metrics), f"metrics of representation {name!r}"),
        "arrays": list(arrays),
        "luxel_version": luxel_version(),
        "created": now(),
    }
    reps = store.frame_dir(k) / REPS
    tmp = _fs.tmp_name(_fs.TMP, name)
    try:
        _ensure_reps_group(store, k)
        if (reps / tmp).exists():
            shutil.rmtree(reps / tmp)
        g = zarr.open_group(reps / tmp, mode="w", zarr_format=3)
        for key, value in arrays.items():
            try:
                write_array(g, key, np.asarray(value), rows=_ROWS)
            except StoreError as exc:
                raise StoreError(f"{store.where(k)}: representation {name!r}: {exc}") from None
        # Attributes last: a group with its attributes is a finished write (belt and braces;
        # the rename below is what makes it visible).
        g.attrs.update(attrs)
        _fs.swap_in(reps, tmp, name)
    except OSError as exc:
        _fs.remove_failed(reps / tmp)
        raise _fs.os_error(reps, exc, f"writing representation {name!r}") from None
    except BaseException:
        _fs.remove_failed(reps / tmp)
        raise


def read_rep(store: "Store", frame: int, name: str) -> tuple[dict[str, np.ndarray], dict, dict]:
    """See :meth:`Store.read_rep`."""
    k = store._check_frame(frame)
    _check_name(store, k, name)
    p = _fs.resolve(store.frame_dir(k) / REPS, name)
    if p is None:
        have = rep_names(store, k)
        raise StoreError(f"{store.where(k)}: no representation {name!r} "
                         f"(stored: {', '.join(have) if have else 'none'})")
    try:
        g = zarr.open_group(p, mode="r", zarr_format=3)
        attrs = dict(g.attrs)
        arrays = {key: np.asarray(g[key][...]) for key in attrs["arrays"]}
        return arrays, dict(attrs["params"]), dict(attrs["metrics"])
    except Exception as exc:
        raise StoreError(f"{store.where(k)}: representation {name!r} is unreadable: "
                         f"{type(exc).__name__}: {exc}") from None


def rep_names(store: "Store", frame: int) -> list[str]:
    """See :meth:`Store.reps`."""
    d = store.frame_dir(frame) / REPS
    if not d.is_dir():
        return []
    names = set()
    for entry in d.iterdir():
        if not (entry / "zarr.json").is_file():
            continue
        if not entry.name.startswith("."):
            names.add(entry.name)
        elif entry.name.startswith(_fs.OLD):
            # A swap cut between its renames: the old copy still counts until recovered.
            names.add(entry.name[len(_fs.OLD):].rsplit("-", 1)[0])
    return sorted(names)


def rep_summary(store: "Store", frame: int) -> dict[str, dict[str, Any]]:
    """name -> {params, metrics, bytes} for each representation of ``frame``."""
    out = {}
    for name in rep_names(store, frame):
        p = _fs.resolve(store.frame_dir(frame) / REPS, name)
        if p is None:
            continue
        try:
            attrs = dict(zarr.open_group(p, mode="r", zarr_format=3).attrs)
        except Exception:
            attrs = {}
        out[name] = {"params": attrs.get("params"), "metrics": attrs.get("metrics"),
                     "bytes": _fs.disk_usage(p)}
    return out
