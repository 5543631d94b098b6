"""A cache of designs computed at set-up, keyed by the digest of everything they depend on.

A design done when a run is set up (the servos for the run's own path, sim.servo_for_path) costs
seconds; the same inputs give the same design, so it is kept: in memory for the process, and on
disk as one small JSON file per key, so that other processes (a sweep's workers, the next
``excavsim run``) find it. The key is a SHA-256 (:func:`digest`) over the design's inputs and
the package's own sources (:func:`excavsim.files.kernel_cache.fingerprint`): a change of the
code that designs is a new key, never a stale design.

The folder is ``EXCAVSIM_CACHE_DIR`` when set, else the user's cache folder of the platform
(``platformdirs.user_cache_dir("excavsim")``, ``~/.cache/excavsim`` on Linux), under
``designs/``. A folder that cannot be written (read-only, full) leaves the memory cache only; a
file that cannot be read back as the JSON object it was (truncated, edited) is a miss and is
written again. Files are written atomically (files.atomic), so a reader never sees half of one.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import hashlib
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from excavsim.files.atomic import write_text_atomic
from excavsim.files.kernel_cache import fingerprint

_MEMORY: dict[str, dict[str, Any]] = {}


def folder() -> Path:
    """Where the designs are kept on disk (see the module docstring)."""
    base = os.environ.get("EXCAVSIM_CACHE_DIR")
    if base:
        return Path(base) / "designs"
    import platformdirs

    return Path(platformdirs.user_cache_dir("excavsim")) / "designs"


@functools.cache
def _code() -> str:
    """The package sources' fingerprint, once per process (they do not change under it)."""
    return fingerprint()


def _feed(h: Any, value: Any) -> None:
    """Feed ``value`` to the hash ``h``, unambiguously, by type."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        h.update(f"<{type(value).__name__}".encode())
        for f in dataclasses.fields(value):
            h.update(f.name.encode() + b"=")
            _feed(h, getattr(value, f.name))
        h.update(b">")
    elif isinstance(value, np.ndarray):
        a = np.ascontiguousarray(value)
        h.update(f"[{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes() if a.dtype != object else repr(a.tolist()).encode())
        h.update(b"]")
    elif isinstance(value, (list, tuple)):
        h.update(b"(")
        for v in value:
            _feed(h, v)
            h.update(b",")
        h.update(b")")
    elif isinstance(value, Mapping):
        h.update(b"{")
        for k in sorted(value):
            h.update(repr(k).encode() + b":")
            _feed(h, value[k])
            h.update(b",")
        h.update(b"}")
    elif isinstance(value, enum.Enum):
        h.update(f"{type(value).__name__}.{value.name};".encode())
    elif value is None or isinstance(value, (bool, int, float, str, np.generic)):
        h.update(f"{type(value).__name__}:{value!r};".encode())
    else:
        raise TypeError(f"design_cache.digest: cannot key a {type(value).__name__}")


def digest(kind: str, *inputs: Any) -> str:
    """The key of a design of ``kind`` from ``inputs`` (dataclasses, arrays, numbers, texts,
    enums, and lists, tuples and dicts of them) and the package's sources."""
    h = hashlib.sha256()
    h.update(kind.encode() + b"\0" + _code().encode() + b"\0")
    for value in inputs:
        _feed(h, value)
    return h.hexdigest()


def _path(kind: str, key: str) -> Path:
    return folder() / f"{kind}-{key[:32]}.json"


def load(kind: str, key: str) -> dict[str, Any] | None:
    """The stored design of ``key``, or None (never stored, or not readable as stored)."""
    if key in _MEMORY:
        return _MEMORY[key]
    try:
        data = json.loads(_path(kind, key).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if (
        not isinstance(data, dict)
        or data.get("key") != key
        or not isinstance(data.get("design"), dict)
    ):
        return None
    _MEMORY[key] = data["design"]
    return data["design"]


def store(kind: str, key: str, design: dict[str, Any]) -> None:
    """Keep ``design`` (a JSON object) for ``key``: in memory, and on disk where it can."""
    _MEMORY[key] = design
    text = json.dumps({"key": key, "design": design}, allow_nan=False)
    try:
        path = _path(kind, key)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(path, text, fsync=False)
    except OSError:  # a cache that cannot be written: memory only
        pass


def clear_memory() -> None:
    """Forget the designs kept in memory (the disk's stay): for tests."""
    _MEMORY.clear()
