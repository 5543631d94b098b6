"""Storage faults of a sweep's output as one-line errors.

Whatever the operating system refuses while a sweep reads or writes under ``--out`` (a read-only
folder, permission denied, a part of the path that is a file, a full disk) becomes a
:class:`StorageError` naming ``--out``, the file and the reason, with what to do; the command line
reports it on one line with exit code 2, like any bad input. What was written before the fault
stays: the finished chunks of an interrupted sweep are complete files, and ``--resume`` continues.
"""

from __future__ import annotations

import errno
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from excavsim.study.variation import SweepError

__all__ = ["StorageError", "storage"]

_HINTS = {
    errno.ENOSPC: "; free some space, then continue with --resume (the finished runs are kept)",
    errno.EDQUOT: "; free some space, then continue with --resume (the finished runs are kept)",
    errno.EROFS: "; give --out a writable folder",
    errno.EACCES: "; give --out a folder you may write",
    errno.EPERM: "; give --out a folder you may write",
    errno.ENOTDIR: "; a part of the path is a file, not a folder",
}


class StorageError(SweepError):
    """The output cannot be read or written (read-only, permission, full, not a folder)."""


@contextmanager
def storage(out: Path, action: str, path: Path) -> Iterator[None]:
    """Turn an :class:`OSError` of ``action`` on ``path`` (for the sweep writing ``out``) into a
    :class:`StorageError`: ``--out OUT: cannot ACTION PATH (reason); hint``."""
    try:
        yield
    except OSError as exc:
        reason = os.strerror(exc.errno) if exc.errno else " ".join(str(exc).split())
        hint = _HINTS.get(exc.errno or 0, "")
        raise StorageError(f"--out {out}: cannot {action} {path} ({reason}){hint}") from None
