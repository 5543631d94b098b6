"""Writing files so that they appear complete or not at all.

Every file excavsim writes (results, sweep chunks and tables, figures, the reproduction's set of
files, the kernel-cache stamp) goes through :func:`write_atomic` (or :func:`write_all_atomic` for a
set of files): the content is written to a temporary name in the target's folder, flushed to disk,
and renamed over the target with :func:`os.replace` (atomic on POSIX and Windows within one
folder). On any failure, an interrupt included, the temporary file is removed and an existing
target is left as it was: a reader sees the old file or the new one, never half of one.

Temporary names are ``.<name>.<pid>-<random>.tmp``: hidden, unique per call (two processes or
threads writing the same target never share a temporary file; the last rename wins), and
recognisable, so a folder can be cleaned of those a killed process left (:data:`TEMPORARY_GLOB`):
the next write of the same target removes the temporaries of writers that no longer run
(:func:`remove_stale_temporaries`), so a SIGKILL mid-write leaves nothing stale for long.
"""

from __future__ import annotations

import contextlib
import glob
import os
from collections.abc import Callable, Mapping
from pathlib import Path

#: A glob matching the temporary files of this module (in the target's folder).
TEMPORARY_GLOB = ".*.tmp"

Writer = Callable[[Path], object]
"""Writes the whole content to the path it is given (a temporary name); its result is ignored."""


def temporary_name(path: Path) -> Path:
    """A fresh temporary name beside ``path``: ``.<name>.<pid>-<random>.tmp``."""
    return path.with_name(f".{path.name}.{os.getpid()}-{os.urandom(6).hex()}.tmp")


def _fsync_file(path: Path) -> None:
    """Flush ``path``'s content to disk (best effort: skipped where the system refuses)."""
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDWR | getattr(os, "O_BINARY", 0))
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _fsync_folder(folder: Path) -> None:
    """Flush a folder's entries (the rename) to disk; POSIX only, best effort."""
    if os.name != "posix":
        return
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _alive(pid: int) -> bool:
    """Whether process ``pid`` exists (POSIX; elsewhere every pid counts as alive)."""
    if os.name != "posix":
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, owned by someone else
        return True
    return True


def remove_stale_temporaries(path: Path) -> list[Path]:
    """Remove the temporary files of ``path`` (``.<name>.<pid>-<random>.tmp``) that a process
    killed while writing it left: those whose pid no longer runs. Another writer's live temporary
    is kept. Returns what was removed."""
    removed = []
    prefix = f".{path.name}."
    for tmp in path.parent.glob(f".{glob.escape(path.name)}.*-*.tmp"):
        pid = tmp.name[len(prefix) :].split("-", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
            with contextlib.suppress(OSError):
                tmp.unlink()
                removed.append(tmp)
    return removed


def write_all_atomic(writers: Mapping[str | Path, Writer], fsync: bool = True) -> list[Path]:
    """Write every file to a temporary name first, then rename them all; the target paths.

    ``writers`` maps each target path to ``write(tmp_path)``. Nothing is renamed until every
    writer has finished, so a failing writer leaves none of the targets changed and no temporary
    file behind (the renames themselves, one per file, are each atomic). ``fsync`` flushes each
    file, and then each folder, to disk before returning.
    """
    temps: dict[Path, Path] = {}
    try:
        for target, write in writers.items():
            path = Path(target)
            if path in temps:
                raise ValueError(f"{path}: given twice")
            if path.parent.is_dir():
                remove_stale_temporaries(path)  # what a writer killed earlier left of this file
            tmp = temporary_name(path)
            temps[path] = tmp
            write(tmp)
            if fsync:
                _fsync_file(tmp)
        for path, tmp in temps.items():
            os.replace(tmp, path)
        if fsync:
            for folder in dict.fromkeys(p.parent for p in temps):
                _fsync_folder(folder)
        return list(temps)
    finally:
        for tmp in temps.values():  # only those not renamed still exist
            with contextlib.suppress(OSError):
                tmp.unlink(missing_ok=True)


def write_atomic(path: str | Path, write: Writer, fsync: bool = True) -> Path:
    """``write(tmp_path)`` to a temporary name beside ``path``, then rename it to ``path``.

    ``path`` appears complete or not at all: when ``write`` (or the rename) fails, the temporary
    file is removed, the exception propagates and an existing ``path`` is untouched. Returns
    ``path`` as a :class:`~pathlib.Path`.
    """
    return write_all_atomic({path: write}, fsync=fsync)[0]


def write_text_atomic(
    path: str | Path, text: str, encoding: str = "utf-8", fsync: bool = True
) -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`write_atomic`)."""
    return write_atomic(path, lambda tmp: tmp.write_text(text, encoding=encoding), fsync=fsync)
